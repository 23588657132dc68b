"""`exohil replay TRACE --as controller|drives`: one side of a trace against our emulation.

    exohil replay TRACE --as drives|controller [--seed N] [--json]

`--as drives`: the recorded controller's frames, at their recorded times in virtual time,
go to our four emulated drives, and what ours answer is compared with what the recorded
drives sent. `--as controller`: the recorded drives' frames go to our controller firmware
(a vendor's drive trace shows what our firmware would have done). Divergences: an event
one side has and the other lacks, a different value (a statusword's state, a controlword,
an SDO answer, an EMCY code), or the same event more than one cycle plus the TPDO1
deadline apart (hostsim/check/replay.py). docs/check.md has the details.

Exit status: 0 no divergence; 1 divergences (printed, and one line on stderr); 2 a bad
argument or a trace that cannot be read.
"""

import json
import sys

from hostsim.cli import args as cli_args


def register(subparsers):
    p = subparsers.add_parser(
        "replay",
        help="replay one side of a CAN trace against our emulation of the other side",
        description="Replay the recorded frames of one side of a trace against our "
        "emulation of the other side, and report where they diverge.",
        epilog="exit status: 0 no divergence, 1 divergences, 2 bad argument or unreadable trace",
    )
    p.add_argument("trace", metavar="TRACE", help="the log file to replay")
    p.add_argument(
        "--as",
        dest="side",
        choices=("controller", "drives"),
        required=True,
        help="which side we emulate: our drives answer the recorded controller, or our "
        "controller answers the recorded drives",
    )
    p.add_argument("--seed", type=cli_args.seed, default=0, metavar="N", help="seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_replay)
    return p


def _value(v):
    return "nothing" if v is None else str(v)


def cmd_replay(args) -> int:
    from hostsim.check.replay import replay
    from hostsim.check.trace import TraceError
    from hostsim.cli.main import UsageError  # here: hostsim.cli.main imports this module

    try:
        result = replay(args.trace, args.side, args.seed)
    except TraceError as exc:
        raise UsageError(str(exc)) from None
    divergences = result["divergences"]
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(
            f"{result['trace']}: {result['frames']} frames, {result['frames_replayed']} of "
            f"the recorded {'controller' if args.side == 'drives' else 'drives'} replayed "
            f"against our {args.side}; {len(result['streams'])} event streams compared, "
            f"{len(divergences)} diverge"
        )
        for d in divergences:
            when = f"{d['time_s']:10.6f} s" if "time_s" in d else "  (counts)  "
            line = (
                f"  {when}  {d['stream']}: {d['kind']}: recorded {_value(d['recorded'])}, "
                f"ours {_value(d['ours'])}"
            )
            if "our_time_s" in d:
                line += f" (at {d['recorded_time_s']:.6f} s and {d['our_time_s']:.6f} s)"
            print(line)
    if not divergences:
        return 0
    sys.stdout.flush()
    print(
        f"exohil: replay diverged: {len(divergences)} streams differ in {args.trace}",
        file=sys.stderr,
    )
    return 1
