"""`exohil campaign`: many seeded lockstep runs from one TOML file (docs/campaigns.md).

    exohil campaign FILE.toml [--workers N] [--scheduler local-dask|tcp://HOST:PORT]
                    [--limit N] [-o RESULTS.parquet|.csv] [--resume] [--json] [--no-progress]

The whole file is checked first (every case parsed as `exohil run` would): a bad file is
one line and exit 2, before anything runs. Rows are written as cases finish; Ctrl-C (or
SIGTERM) stops at once, keeps every finished row and prints the summary of those (exit
130); --resume runs only the cases whose id has no row yet. Exit 1 when a case errored,
timed out or failed its run checks (one line each kind on stderr), else 0.
"""

import argparse
import json
import os
import re
import signal
import sys

from hostsim.cli import args as cli_args

_ADDRESS = re.compile(r"^(tcp|tls)://[^\s/:]+:\d+$")


def scheduler(text: str) -> str:
    if text == "local-dask" or _ADDRESS.match(text):
        return text
    raise argparse.ArgumentTypeError(f"scheduler must be local-dask or tcp://HOST:PORT: {text!r}")


def results_path(text: str) -> str:
    if not text.lower().endswith((".parquet", ".pq", ".csv")):
        raise argparse.ArgumentTypeError(f"results must be .parquet, .pq or .csv: {text!r}")
    return cli_args.output_file(text)


def register(subparsers):
    p = subparsers.add_parser(
        "campaign",
        help="run many seeded lockstep runs from a TOML file, locally or on Dask",
        description="Run the cases of a campaign file (each an `exohil run` argument list) "
        "on local worker processes or a Dask cluster; write one row per case (Parquet or CSV "
        "by suffix) and print, per group, the distribution of the figures and the worst case "
        "with its replay command. docs/campaigns.md describes the file.",
    )
    p.add_argument("file", metavar="FILE.toml", help="the campaign file")
    p.add_argument(
        "--workers",
        type=cli_args.integer_in("workers", 1, 1024),
        default=None,
        metavar="N",
        help="local worker processes, or local-dask workers (default: the CPU count)",
    )
    p.add_argument(
        "--scheduler",
        type=scheduler,
        default=None,
        metavar="ADDRESS",
        help="local-dask (a Dask LocalCluster on 127.0.0.1) or tcp://HOST:PORT (a running "
        "Dask scheduler); default: a local process pool",
    )
    p.add_argument(
        "--limit",
        type=cli_args.integer_in("limit", 1),
        default=None,
        metavar="N",
        help="run only the first N cases (to try a file)",
    )
    p.add_argument(
        "-o",
        "--output",
        type=results_path,
        default=None,
        metavar="RESULTS",
        help="results table, .parquet or .csv (default: FILE's name with .parquet, here)",
    )
    p.add_argument(
        "--resume", action="store_true", help="keep RESULTS and run only the missing cases"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object at the end")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_campaign)
    return p


def cmd_campaign(args) -> int:
    from hostsim.campaign import results, spec
    from hostsim.cli.main import UsageError

    try:
        campaign = spec.load(args.file)
        cases = campaign.cases()
        campaign.check(cases)
    except spec.CampaignError as exc:
        raise UsageError(f"{args.file}: {exc}") from None
    if args.limit is not None:
        cases = cases[: args.limit]
    output = args.output or os.path.splitext(os.path.basename(args.file))[0] + ".parquet"
    if results.is_parquet(output):
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise UsageError(
                "Parquet results need pyarrow (pip install pyarrow), or use -o X.csv"
            ) from None
    executor = _executor(args)
    try:
        table = results.open_table(output, args.resume)
    except FileExistsError:
        raise UsageError(f"{output} exists: --resume continues it, or choose another -o") from None
    ids = {c.case_id for c in cases}
    done = {r["case_id"] for r in table.rows}
    todo = [c for c in cases if c.case_id not in done]
    try:
        interrupted, lost = _run(executor, table, todo, campaign.timeout_s, args)
    finally:  # whatever stopped it, the finished rows end in RESULTS
        table.close()
    mine = [r for r in table.rows if r["case_id"] in ids]
    return _report(args, campaign, cases, mine, output, interrupted, lost)


def _executor(args):
    from hostsim.campaign import executors
    from hostsim.cli.main import UsageError

    workers = args.workers or os.cpu_count() or 1
    if args.scheduler is None:
        return executors.LocalPool(workers)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError("--scheduler needs Dask distributed (pip install distributed)") from None
    return executors.DaskCluster(args.scheduler, workers)


def _run(executor, table, todo, timeout_s, args):
    """Run the missing cases; (interrupted, why the workers were lost or None)."""
    from hostsim.campaign import executors

    if not todo:
        return False, None
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(todo),
            unit="case",
            desc="campaign",
            disable=None,
            file=sys.stderr,
            dynamic_ncols=True,
        )
    failed = 0
    executor.workers = min(executor.workers, len(todo))  # no process without a case
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with executor as ex:
            workers = ex.threads() if hasattr(ex, "threads") else ex.workers
            size = executors.batch_size(len(todo), workers)
            work = executors.batches([c.payload() for c in todo], size)
            for rows in ex.run(work, timeout_s):
                table.append(rows)
                failed += sum(1 for r in rows if r.get("status") != "ok")
                if bar is not None:
                    bar.set_postfix_str(f"{failed} not ok", refresh=False)
                    bar.update(len(rows))
    except KeyboardInterrupt:
        return True, None
    except executors.WorkerLost as exc:
        return False, str(exc)
    except OSError as exc:  # a scheduler that does not answer
        if "timed out" in str(exc).lower() or isinstance(exc, ConnectionError):
            from hostsim.cli.main import UsageError

            raise UsageError(f"cannot reach the scheduler {args.scheduler}: {exc}") from None
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        if bar is not None:
            bar.close()
    return False, None


def _terminate(signum, frame):
    raise KeyboardInterrupt


def _report(args, campaign, cases, rows, output, interrupted, lost) -> int:
    from hostsim.campaign.summary import FAILED, format_groups, summarise

    groups = summarise(rows, campaign.worst)
    failed = sum(1 for r in rows if r.get("status") in FAILED)
    run_failed = sum(1 for r in rows if r.get("status") == "run-failed")
    if args.json:
        print(
            json.dumps(
                {
                    "cases": len(cases),
                    "done": len(rows),
                    "failed": failed,
                    "run_failed": run_failed,
                    "interrupted": interrupted,
                    "results": output,
                    "groups": groups,
                },
                sort_keys=True,
            )
        )
    else:
        print(format_groups(groups))
        print(f"results: {output} ({len(rows)} of {len(cases)} cases)")
    sys.stdout.flush()
    missing = len(cases) - len(rows)
    if lost:
        print(f"exohil: campaign stopped: {lost}; --resume runs the rest", file=sys.stderr)
    if interrupted:
        print(
            f"exohil: campaign interrupted: {missing} cases not run; --resume runs them",
            file=sys.stderr,
        )
        return 130
    if failed:
        print(f"exohil: campaign: {failed} cases errored or timed out", file=sys.stderr)
    if run_failed:
        print(f"exohil: campaign: {run_failed} runs failed their checks", file=sys.stderr)
    return 1 if (failed or run_failed or lost) else 0
