"""`exohil faults` and the `--fault SPEC` argument type of `exohil run`.

    exohil faults [--json]
        every fault kind (hostsim/faults/kinds.py): its syntax, target, value, whether it
        takes a duration, one example, what it does. JSON: a list of objects {kind, syntax,
        target, value, duration, example, description} in the table's order.

`fault_spec` is the argparse type of `run --fault`: a malformed spec is one line ("argument
--fault: fault spec 'drop@3s': drop needs a target: ...") and exit status 2, as every
bad argument (hostsim/cli/args.py). docs/faults.md explains every kind.
"""

import argparse
import json
import textwrap

from hostsim.faults import KINDS, FaultSpecError, parse_spec


def fault_spec(text: str):
    try:
        return parse_spec(text)
    except FaultSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cmd_faults(args) -> int:
    rows = [kind.as_dict() for kind in KINDS.values()]
    if args.json:
        print(json.dumps(rows, sort_keys=True))
        return 0
    print("fault spec: KIND[:TARGET]@TIME[+DURATION][:VALUE]; times with s, ms or us;")
    print("no duration: to the end of the run. docs/faults.md has the details.")
    for row in rows:
        print()
        print("%s    e.g. %s" % (row["syntax"], row["example"]))
        print(
            "  target: %s; value: %s; duration: %s" % (row["target"], row["value"], row["duration"])
        )
        for line in textwrap.wrap(row["description"], 92):
            print("  " + line)
    return 0


def register(subparsers):
    p = subparsers.add_parser(
        "faults",
        help="list the fault kinds `run --fault` takes, with their syntax",
        description="The fault kinds of `exohil run --fault KIND[:TARGET]@TIME[+DURATION]"
        "[:VALUE]` (repeatable), each with its syntax and one example.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON list")
    p.set_defaults(func=cmd_faults)
    return p
