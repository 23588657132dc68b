"""`exohil budget`: the bus budget of the control cycle (protocol/budget.py) from the shell.

    exohil budget [--rate HZ] [--bitrate BPS] [--fd --data-bitrate BPS] [--limit PCT] [--json]

Prints a table of the frame types of one steady-state cycle (bits with no stuff bits and
with worst-case stuffing, frames per cycle, bits and bus time per cycle), the totals, the
load in % and the margin against the limit (default 60 %). Exit status 1, with one line on
stderr, when the worst-case load is over the limit (the table or JSON is printed anyway).
JSON keys: those of protocol.budget.BudgetResult.as_dict().

A bad argument goes through the parser's error(): in hostsim/cli/main.py one line
"exohil: error: ..." and exit status 2. hostsim/cli/main.py calls register(subparsers).
"""

import json
import sys

from hostsim.cli import args as cli_args
from protocol import units

# protocol/budget.py (and its fractions, decimal) loads when the command runs, not with the
# parser of every command; tests/system/test_cli.py checks this copy of its default
DEFAULT_LIMIT_PCT = 60.0

EXIT_OVER_LIMIT = 1


def _num(x, digits=1):
    s = f"{x:.{digits}f}"
    return s.rstrip("0").rstrip(".") if "." in s else s


def _cob_ids(cob_ids):
    """0x080, 0x201-0x204, 0x701-0x704,0x710: runs of consecutive identifiers."""
    runs = []
    for can_id in cob_ids:
        if runs and can_id == runs[-1][1] + 1:
            runs[-1][1] = can_id
        else:
            runs.append([can_id, can_id])
    return ",".join("0x%03X" % a if a == b else "0x%03X-0x%03X" % (a, b) for a, b in runs)


def format_table(result):
    """The budget as text: one row per frame type, then totals, load and margin."""
    from protocol import budget

    fd = result.fd
    lines = [
        "bus budget: %s Hz (cycle %s us) on %s, limit %s %%"
        % (
            _num(float(result.rate_hz), 3),
            _num(float(result.cycle_us), 3),
            budget.describe_bus(result),
            _num(result.limit_pct, 3),
        ),
        "bits: nominal = no stuff bits, worst = worst-case stuffing; intermission included"
        + ("; FD bits are arbitration+data phase" if fd else ""),
        "",
    ]
    bits_w = 9 if fd else 5
    header = (
        f"{'frame':<10} {'COB-IDs':<17} {'bytes':>5} {'nominal':>{bits_w}} "
        f"{'worst':>{bits_w}} {'us nom':>7} {'us worst':>8} {'frames/cyc':>10} "
        f"{'bits/cyc nom':>12} {'worst':>8} {'us/cyc worst':>12}"
    )
    lines.append(header)
    lines.append("-" * len(header))
    for f in result.frames:
        if fd:
            nom = f"{f.arbitration_bits_nominal}+{f.data_phase_bits_nominal}"
            worst = f"{f.arbitration_bits_worst}+{f.data_phase_bits_worst}"
        else:
            nom, worst = str(f.bits_nominal), str(f.bits_worst)
        lines.append(
            f"{f.name:<10} {_cob_ids(f.cob_ids):<17} {f.data_bytes:>5} {nom:>{bits_w}} "
            f"{worst:>{bits_w}} {float(f.time_us_nominal):>7.1f} {float(f.time_us_worst):>8.1f} "
            f"{float(f.frames_per_cycle):>10.3f} {float(f.bits_per_cycle_nominal):>12.1f} "
            f"{float(f.bits_per_cycle_worst):>8.1f} {float(f.time_us_per_cycle_worst):>12.1f}"
        )
    lines.append("-" * len(header))
    lines.append(
        f"{'total':<10} {'':<17} {'':>5} {'':>{bits_w}} {'':>{bits_w}} {'':>7} {'':>8} "
        f"{float(result.frames_per_cycle):>10.3f} {float(result.bits_per_cycle_nominal):>12.1f} "
        f"{float(result.bits_per_cycle_worst):>8.1f} "
        f"{float(result.time_us_per_cycle_worst):>12.1f}"
    )
    lines.append("")
    lines.append(
        "bus time per cycle: %.1f us nominal, %.1f us worst case of %s us"
        % (
            float(result.time_us_per_cycle_nominal),
            float(result.time_us_per_cycle_worst),
            _num(float(result.cycle_us), 3),
        )
    )
    lines.append(
        "load: %.1f %% nominal, %.1f %% worst case; limit %s %%, margin %.1f points (%s)"
        % (
            result.load_pct_nominal,
            result.load_pct_worst,
            _num(result.limit_pct, 3),
            result.margin_pct,
            "OVER THE LIMIT" if result.over_limit else "ok",
        )
    )
    return "\n".join(lines)


def cmd_budget(args):
    parser = args.budget_parser
    if args.data_bitrate is not None and not args.fd:
        parser.error("--data-bitrate applies to CAN FD only: add --fd")
    if args.fd and args.data_bitrate is None:
        parser.error("--fd needs --data-bitrate BPS (the data-phase bitrate)")
    if args.fd and args.data_bitrate < args.bitrate:
        parser.error(
            f"--data-bitrate {args.data_bitrate} is below the nominal bitrate {args.bitrate}"
        )
    from protocol import budget

    try:
        result = budget.bus_budget(
            rate_hz=args.rate,
            bitrate=args.bitrate,
            fd=args.fd,
            data_bitrate=args.data_bitrate,
            limit_pct=args.limit,
        )
    except ValueError as exc:
        parser.error(str(exc))
    verdict = budget.check(result)
    if args.json:
        print(json.dumps(result.as_dict(), sort_keys=True))
    else:
        print(format_table(result))
    if not verdict.ok:
        print(f"exohil: budget refused: {verdict.message}", file=sys.stderr)
        return EXIT_OVER_LIMIT
    return 0


def register(subparsers):
    """Add the `budget` subcommand to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser(
        "budget",
        help="bus budget of the control cycle: bits, load and margin (classic CAN or CAN FD)",
        description="Bus budget of one steady-state control cycle, derived from the spec. "
        "Exit status 1 when the worst-case load is over the limit.",
    )
    p.add_argument(
        "--rate",
        type=cli_args.rate_hz,
        default=None,
        metavar="HZ",
        help="control cycles per second (default: 1 / 0x1006, 500 Hz)",
    )
    p.add_argument(
        "--bitrate",
        type=cli_args.bitrate,
        default=units.DEFAULT_BITRATE,
        metavar="BPS",
        help="classic bitrate, or the CAN FD nominal (arbitration) bitrate (default 1000000)",
    )
    p.add_argument("--fd", action="store_true", help="CAN FD frames with bit-rate switch")
    p.add_argument(
        "--data-bitrate",
        type=cli_args.data_bitrate,
        default=None,
        metavar="BPS",
        help="CAN FD data-phase bitrate (with --fd; at least --bitrate)",
    )
    p.add_argument(
        "--limit",
        type=cli_args.limit_pct,
        default=DEFAULT_LIMIT_PCT,
        metavar="PCT",
        help=f"worst-case load limit in %% (default {DEFAULT_LIMIT_PCT:g})",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_budget, budget_parser=p)
    return p
