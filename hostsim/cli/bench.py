"""`exohil bench`: the speed benchmarks of hostsim/bench/ (docs/bench.md).

    exohil bench [--quick] [--json] [-o FILE] [--only NAME[,NAME...]] [--baseline DIR]
        runs the registered benchmarks (about 15 min; --quick about 3 min) and prints the
        headline figures (median [min..max] of the repeats) or, with --json, one JSON
        document {meta, headline, benchmarks}; -o writes that document to FILE too.
        --baseline DIR measures another checkout of the repository as well (the figures
        that run in subprocesses: real-time factor, instructions per cycle, start-up), for
        before/after figures from one run.

A benchmark that fails is reported on stderr and the command exits 1 after printing what
the others measured.
"""

import argparse
import json
import os
import sys

from hostsim.cli import args as cli_args


def _baseline_dir(text: str) -> str:
    if not os.path.isdir(os.path.join(text, "hostsim")):
        raise argparse.ArgumentTypeError(f"not a checkout of exohil (no hostsim/): {text}")
    return os.path.abspath(text)


def _names(text: str) -> list[str]:
    from hostsim.bench import load

    names = [n for n in text.split(",") if n]
    unknown = [n for n in names if n not in load()]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            "unknown benchmark %r: use %s" % (",".join(unknown) or text, ", ".join(load()))
        )
    return names


def _fmt(fig) -> str:
    if isinstance(fig, dict) and "median" in fig:
        return "%g [%g..%g] n=%d" % (fig["median"], fig["min"], fig["max"], fig["n"])
    if isinstance(fig, dict):
        return json.dumps(fig, sort_keys=True)
    return str(fig)


def _table(doc) -> str:
    lines = [
        "exohil bench (%s sizes, commit %s)" % (doc["meta"]["sizes"]["name"], doc["meta"]["commit"])
    ]
    for key, fig in doc["headline"].items():
        lines.append("  %-30s %s" % (key, _fmt(fig)))
    for name, out in doc["benchmarks"].items():
        if "skipped" in out:
            lines.append("  %-30s skipped: %s" % (name, out["skipped"]))
        elif "error" in out:
            lines.append("  %-30s FAILED: %s" % (name, out["error"]))
    return "\n".join(lines)


def cmd_bench(args) -> int:
    from hostsim import bench

    sizes = bench.SIZES["quick" if args.quick else "full"]
    failed = []

    def progress(name):
        print("exohil bench: %s ..." % name, file=sys.stderr, flush=True)

    doc = bench.run(sizes, only=args.only, progress=progress, baseline=args.baseline, failed=failed)
    text = json.dumps(doc, indent=1, sort_keys=True)
    if args.output:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    print(text if args.json else _table(doc))
    for name, message in failed:
        print("exohil: bench failed: %s: %s" % (name, message), file=sys.stderr)
    return 1 if failed else 0


def register(subparsers):
    p = subparsers.add_parser(
        "bench",
        help="measure speed: real-time factor, cost split, firmware step, bus, start-up",
        description="Run the speed benchmarks (docs/bench.md) and print their figures.",
    )
    p.add_argument("--quick", action="store_true", help="smaller sizes, about 3 minutes")
    p.add_argument("--json", action="store_true", help="print the whole JSON document")
    p.add_argument(
        "-o", "--output", type=cli_args.output_file, metavar="FILE", help="write the JSON here"
    )
    p.add_argument("--only", type=_names, metavar="NAME[,NAME]", help="run only these benchmarks")
    p.add_argument(
        "--baseline",
        type=_baseline_dir,
        metavar="DIR",
        help="another checkout to measure as well (before/after in one run)",
    )
    p.set_defaults(func=cmd_bench)
    return p
