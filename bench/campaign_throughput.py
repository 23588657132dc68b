"""Throughput of `exohil campaign` on 1 and 2 local workers and on a 2-worker Dask
LocalCluster; the cost of scheduling a batch; memory per worker over many cases.

    python bench/campaign_throughput.py [--cases 16] [--duration 2]
    python bench/campaign_throughput.py --memory 1000 [--duration 0.1]

Throughput: one campaign of N rod-exercise cases (seeds 0..N-1, D s simulated each) run
three times, each a fresh pool or cluster, wall time from the command's start to its end
(worker start-up included). Ratios are against the 1-worker run of the same invocation.
Overhead: the share of worker time that is not a case running, 1 - sum(case wall) /
(workers x wall): start-up, dispatch, result writing, and the idle tail. Dispatch alone:
the round trip of empty batches (no case) through each executor, per batch, against the
mean batch of the campaign.

Memory (--memory N): N short cases on 2 local workers; every row carries its worker's pid
and resident set size after the case (worker.rss_MB); printed per worker at every tenth
of its cases and the last, with the least-squares slope in MB per 1000 cases, over all
its cases and over the second half.

On a shared machine the figures move with the load: compare the ratios of one invocation.
"""

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from hostsim.campaign import executors, results  # noqa: E402
from hostsim.cli import main as cli  # noqa: E402

CAMPAIGN = """
[campaign]
base = "--scenario rod-exercise --duration {duration}"
[axes]
seed = {{ range = [0, {cases}] }}
"""


def run(path, out, extra):
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(["campaign", path, "-o", out, "--no-progress", "--json", *extra])
    wall = time.perf_counter() - t0
    if status != 0:
        raise SystemExit(f"campaign failed ({status})")
    return wall, results.read_rows(out)


def dispatch_cost(executor, n=40):
    """Seconds per empty batch through the executor (after its start-up)."""
    with executor as ex:
        list(ex.run([[] for _ in range(4)], None))  # warm: workers up and imported
        t0 = time.perf_counter()
        list(ex.run([[] for _ in range(n)], None))
        return (time.perf_counter() - t0) / n


def throughput(args, tmp):
    path = os.path.join(tmp, "c.toml")
    with open(path, "w") as f:
        f.write(CAMPAIGN.format(duration=args.duration, cases=args.cases))
    report = {}
    for name, workers, extra in [
        ("local-1", 1, ["--workers", "1"]),
        ("local-2", 2, ["--workers", "2"]),
        ("local-dask-2", 2, ["--scheduler", "local-dask", "--workers", "2"]),
    ]:
        out = os.path.join(tmp, name + ".parquet")
        wall, rows = run(path, out, extra)
        busy = sum(r["case_wall_s"] for r in rows)
        report[name] = {
            "wall_s": wall,
            "cases_per_s": len(rows) / wall,
            "case_wall_s_mean": busy / len(rows),
            "overhead_pct": 100 * (1 - busy / (workers * wall)),
            "batch": executors.batch_size(len(rows), workers),
        }
    base = report["local-1"]["cases_per_s"]
    for r in report.values():
        r["speedup"] = r["cases_per_s"] / base
    for name, ex in [
        ("local-2", executors.LocalPool(2)),
        ("local-dask-2", executors.DaskCluster("local-dask", 2)),
    ]:
        per_batch = dispatch_cost(ex)
        r = report[name]
        r["dispatch_ms_per_batch"] = 1e3 * per_batch
        r["dispatch_pct_of_batch"] = 100 * per_batch / (r["batch"] * r["case_wall_s_mean"])
    return report


def memory(args, tmp):
    path = os.path.join(tmp, "m.toml")
    with open(path, "w") as f:
        f.write(CAMPAIGN.format(duration=args.duration, cases=args.memory))
    out = os.path.join(tmp, "m.parquet")
    wall, rows = run(path, out, ["--workers", "2"])
    per_worker = {}
    for r in sorted(rows, key=lambda r: r["case_index"]):
        per_worker.setdefault(r["worker.pid"], []).append(r["worker.rss_MB"])
    report = {"cases": len(rows), "wall_s": wall, "workers": {}}
    for pid, rss in per_worker.items():
        x = np.arange(len(rss))
        slope = np.polyfit(x, rss, 1)[0] * 1000 if len(rss) > 1 else 0.0
        half = len(rss) // 2
        report["workers"][str(pid)] = {
            "cases": len(rss),
            "rss_MB_at_tenths": [round(rss[len(rss) * k // 10], 2) for k in range(10)]
            + [round(rss[-1], 2)],
            "rss_MB_max": max(rss),
            "slope_MB_per_1000_cases": float(slope),
            "slope_second_half_MB_per_1000_cases": float(
                np.polyfit(x[half:], rss[half:], 1)[0] * 1000
            )
            if len(rss) > 3
            else 0.0,
        }
    return report


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=16)
    p.add_argument("--duration", type=float, default=None, help="simulated s per case")
    p.add_argument("--memory", type=int, default=None, metavar="N")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="exohil-bench-") as tmp:
        if args.memory:
            args.duration = args.duration or 0.1
            report = memory(args, tmp)
        else:
            args.duration = args.duration or 2.0
            report = throughput(args, tmp)
    report["load_average"] = os.getloadavg()
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
