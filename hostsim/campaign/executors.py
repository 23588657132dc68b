"""Where a campaign's batches run: a local process pool, or a Dask distributed cluster.

    LocalPool(n)                    n "spawn" worker processes (concurrent.futures)
    DaskCluster("local-dask", n)    a distributed.LocalCluster of n single-threaded worker
                                    processes on 127.0.0.1, no dashboard
    DaskCluster("tcp://HOST:PORT")  the scheduler of a running cluster (`dask scheduler`,
                                    `dask worker tcp://HOST:PORT` on each machine)

Each is a context manager whose `run(batches, timeout_s)` yields one batch's rows as it
finishes, in whatever order. Leaving the context early (Ctrl-C, an error) stops at once:
local workers are terminated, Dask futures cancelled and a local cluster closed; rows not
yet yielded are lost and --resume runs those cases again. Every case is seeded by its own
arguments, so where and in which order it runs changes nothing in its row.

`distributed` is imported only on the Dask path. Batches: `batch_size` keeps a few batches
per worker in flight (load balance at the end) and at most MAX_BATCH cases per batch, so
that a batch lasts seconds and its dispatch (under a millisecond on the local pool, 15 to
30 ms on a loaded local Dask cluster: bench/campaign_throughput.py) stays far below 5 %.
"""

import concurrent.futures
import multiprocessing
import signal

from hostsim.campaign.case import run_batch

MAX_BATCH = 8
BATCHES_PER_WORKER = 4


class WorkerLost(RuntimeError):
    """A local worker process died (killed, out of memory): the pool cannot go on."""


def batch_size(n_cases: int, workers: int) -> int:
    return max(1, min(MAX_BATCH, n_cases // max(1, workers * BATCHES_PER_WORKER)))


def batches(payloads: list, size: int) -> list[list]:
    return [payloads[i : i + size] for i in range(0, len(payloads), size)]


def error_rows(batch: list[dict], error: str) -> list[dict]:
    """Rows for a batch whose task failed as a whole (a Dask worker it killed)."""
    rows = []
    for p in batch:
        row = {k: p[k] for k in ("case_id", "case_index", "group", "repeat")}
        row.update(status="error", error=error)
        rows.append(row)
    return rows


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the parent alone decides what stops
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalPool:
    def __init__(self, workers: int):
        self.workers = workers
        self._pool = None

    def __enter__(self):
        self._pool = concurrent.futures.ProcessPoolExecutor(
            self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_sigint,
        )
        return self

    def run(self, work: list[list], timeout_s):
        futures = [self._pool.submit(run_batch, b, timeout_s) for b in work]
        for fut in concurrent.futures.as_completed(futures):
            try:
                yield fut.result()
            except concurrent.futures.process.BrokenProcessPool as exc:
                raise WorkerLost(f"a worker process died: {exc}") from None

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self._pool.shutdown(wait=True)
            return False
        # running batches would finish first: stop their processes instead (no public API)
        processes = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            p.terminate()
        for p in processes:
            p.join(5)
        return False


class DaskCluster:
    def __init__(self, address: str, workers: int):
        self.address = address
        self.workers = workers
        self.client = None
        self.cluster = None

    def __enter__(self):
        import logging

        from distributed import Client, LocalCluster

        if self.address == "local-dask":
            self.cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self.client = Client(self.cluster)
        else:
            self.client = Client(self.address, timeout="10s")
        return self

    def threads(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def run(self, work: list[list], timeout_s):
        import uuid

        from distributed import as_completed

        # named by a batch's first case (for the dashboard), unique per submission
        futures = {
            self.client.submit(
                run_batch,
                b,
                timeout_s,
                pure=False,
                key="exohil-cases-%s-%s" % (b[0]["case_id"] if b else "none", uuid.uuid4().hex),
            ): b
            for b in work
        }
        self._futures = list(futures)
        for fut in as_completed(futures):
            if fut.status == "finished":
                yield fut.result()
            else:  # the task itself failed: e.g. KilledWorker after it killed workers
                exc = fut.exception()
                yield error_rows(futures[fut], f"{type(exc).__name__}: {exc}".splitlines()[0])

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is not None and getattr(self, "_futures", None):
                self.client.cancel(self._futures)
        finally:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        return False
