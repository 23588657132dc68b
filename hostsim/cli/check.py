"""`exohil check TRACE`: a recorded CAN session checked against the exohil contract.

    exohil check TRACE [--nodes 1-4] [--json] [--report FILE.md] [--no-progress]

TRACE is any log python-can reads by its name: .log (candump -l), .asc and .blf (Vector),
.trc (PEAK), .csv, or a text one gzipped. Every rule of hostsim/check/rules.py is applied
(docs/check.md explains each); the output is the summary table (rules checked, passed,
violated) and each violation with its time, frame, rule and what was expected. `--json`
prints one object instead: `rules_checked`, `violations` (a list of {time_s, rule, can_id,
expected, found}), the per-rule table and the SYNC interval statistics. `--report` also
writes the result as Markdown, for the vendor. A progress bar counts frames on stderr, on a
terminal only.

Exit status: 0 no violation; 1 at least one (the result is printed anyway, and one line
on stderr says how many); 2 a bad argument or a trace that cannot be read (one line).
"""

import argparse
import json
import sys

from hostsim.cli import args as cli_args
from protocol import ids

EXIT_VIOLATIONS = 1


def node_list(text: str) -> tuple:
    """'1-4', '2', '1,3': drive node ids of the contract, ascending."""
    nodes = set()
    for part in text.split(","):
        lo, dash, hi = part.strip().partition("-")
        try:
            first = int(lo)
            last = int(hi) if dash else first
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"drive node ids like 1-4 or 1,3, not {text!r}"
            ) from None
        if first > last:
            raise argparse.ArgumentTypeError(f"range {part!r} runs backwards")
        for n in range(first, last + 1):
            if n not in ids.DRIVE_NODE_IDS:
                raise argparse.ArgumentTypeError(
                    f"{n} is not a drive of the contract "
                    f"({ids.DRIVE_NODE_IDS[0]}..{ids.DRIVE_NODE_IDS[-1]})"
                )
            nodes.add(n)
    return tuple(sorted(nodes))


def register(subparsers):
    p = subparsers.add_parser(
        "check",
        help="check a recorded CAN trace against the protocol, rule by rule",
        description="Check a CAN trace (.log, .asc, .blf, .trc, .csv) against the exohil "
        "contract: frames, NMT, SDO, heartbeat, SYNC, PDO timing, CiA 402 and EMCY, and the "
        "controller's set-up. docs/check.md explains every rule.",
        epilog="exit status: 0 no violation, 1 violations found, 2 bad argument or unreadable "
        "trace",
    )
    p.add_argument("trace", metavar="TRACE", help="the log file to check")
    p.add_argument(
        "--nodes",
        type=node_list,
        default=ids.DRIVE_NODE_IDS,
        metavar="1-4",
        help="the drives to check (default 1-4); frames of the others are skipped",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--report",
        type=cli_args.output_file,
        default=None,
        metavar="FILE.md",
        help="also write the result as Markdown",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_check)
    return p


def cmd_check(args) -> int:
    from hostsim.check import report
    from hostsim.check.engine import check_trace
    from hostsim.check.trace import TraceError
    from hostsim.cli.main import UsageError  # here: hostsim.cli.main imports this module

    bar = None
    progress = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(unit=" frames", delay=1.0, disable=None, leave=False, file=sys.stderr)

        def progress(n):
            bar.update(n - bar.n)

    try:
        result = check_trace(args.trace, args.nodes, progress)
    except TraceError as exc:
        raise UsageError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    d = result.as_dict()
    if args.report:
        try:
            with open(args.report, "w", encoding="utf-8") as f:
                f.write(report.markdown(d))
        except OSError as exc:
            raise UsageError(f"cannot write {args.report!r}: {exc.strerror}") from None
    if args.json:
        print(json.dumps(d, sort_keys=True))
    else:
        print(report.text(d))
    if result.ok:
        return 0
    sys.stdout.flush()
    print(
        f"exohil: check failed: {d['violations_total']} violations of "
        f"{d['rules_violated']} rules in {args.trace}",
        file=sys.stderr,
    )
    return EXIT_VIOLATIONS
