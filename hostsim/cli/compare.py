"""`exohil compare`: the PD baseline and a tracker with each synchronisation strategy.

    exohil compare [--scenario NAME] [--plant coupled|independent] [--seeds N]
                   [--tracker pd|backstepping] [--duration S] [--push-force N]
                   [--plot DIR] [--json] [--no-progress]

Runs every combination (hostsim/compare.py) in lockstep on seeds 0..N-1 with drifting LuGre
friction and the push disturbance, and prints one table (or one JSON object: `strategies`
-> name -> figures; names pd_baseline, parallel, master_slave, relative_coupling,
deviation_coupling, mean_deviation_coupling). --plot DIR writes the paper's Figures 9-12
for our system (hostsim/compare_plot.py). docs/synchronisation.md explains the figures.

Exit status: 0; 1 when a run was stopped by the supervisor or never tracked (the figures
are printed anyway, one line on stderr per such run, `exohil: compare: run stopped: ...`);
2 a bad argument (an unknown tracker among them), one line.
"""

import json
import math
import sys

from hostsim.cli import args as cli_args
from hostsim.cli.progress import simulated_seconds_bar
from hostsim.scenario import DEFAULT_SCENARIO, SCENARIOS
from hostsim.system import PLANTS

COLUMNS = (
    ("rms_tracking_error_mm", "track rms", "%.3f"),
    ("max_tracking_error_mm", "track max", "%.3f"),
    ("rms_sync_error_mm", "sync12 rms", "%.3f"),
    ("max_sync_error_mm", "sync12 max", "%.3f"),
    ("rms_mean_deviation_mm", "meandev rms", "%.3f"),
    ("max_mean_deviation_mm", "meandev max", "%.3f"),
    ("posture_error_deg", "posture deg", "%.2f"),
    ("peak_internal_force_N", "F_int N", "%.1f"),
    ("peak_torque_mNm", "torque mNm", "%.1f"),
    ("electrical_energy_J", "energy J", "%.1f"),
    ("saturated_cycles", "sat", "%d"),
    ("stopped_runs", "stops", "%d"),
)
MAX_SEEDS = 100


def plot_dir(text: str) -> str:
    """A folder for the pictures: one that exists, or one to make in a folder that exists."""
    import argparse
    import os

    if os.path.exists(text) and not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"--plot needs a directory, {text!r} is a file")
    parent = os.path.dirname(os.path.abspath(text))
    if not os.path.isdir(parent):
        raise argparse.ArgumentTypeError(f"directory does not exist: {parent}")
    return text


def register(subparsers):
    from hostsim.compare import known_trackers

    p = subparsers.add_parser(
        "compare",
        help="compare the PD baseline and a tracker with each synchronisation strategy",
        description="Run the PD baseline and TRACKER with each synchronisation strategy on "
        "the same seeds (lockstep, drifting LuGre friction, a push on rod 2 as the "
        "disturbance) and print one table of tracking, synchronisation and effort figures.",
    )
    p.add_argument(
        "--scenario",
        choices=sorted(SCENARIOS),
        default=DEFAULT_SCENARIO,
        help=f"what the rods are asked to do (default {DEFAULT_SCENARIO})",
    )
    p.add_argument("--plant", choices=PLANTS, default="coupled", help="default coupled")
    p.add_argument(
        "--seeds",
        type=cli_args.integer_in("--seeds", 1, MAX_SEEDS),
        default=1,
        metavar="N",
        help="run every combination on seeds 0..N-1 (default 1)",
    )
    p.add_argument(
        "--tracker",
        default="backstepping",
        metavar="T",
        help="the tracker run with each strategy (default backstepping; this build has: "
        + ", ".join(known_trackers())
        + ")",
    )
    p.add_argument(
        "--duration",
        type=cli_args.seconds,
        default=None,
        metavar="S",
        help="simulated seconds per run (default: the scenario's; lumbar 25 s)",
    )
    p.add_argument(
        "--push-force",
        type=cli_args.positive_number("push force", "N", 1000.0),
        default=None,
        metavar="N",
        help="the disturbance: rod 2 pushed for 3 s from 12 s (default 100 N, below the "
        "supervisor's limits)",
    )
    p.add_argument("--no-push", action="store_true", help="no disturbance (friction drift only)")
    p.add_argument(
        "--plot",
        type=plot_dir,
        default=None,
        metavar="DIR",
        help="write fig09_rod_lengths.png .. fig12_sync_error.png into DIR (needs matplotlib)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_compare)
    return p


def cmd_compare(args) -> int:
    from hostsim import compare
    from hostsim.cli.main import UsageError

    if args.tracker not in compare.known_trackers():
        raise UsageError(
            "unknown tracker %r: this build has %s"
            % (args.tracker, ", ".join(compare.known_trackers()))
        )
    if args.no_push and args.push_force is not None:
        raise UsageError("--no-push and --push-force exclude each other")
    if args.plot:
        from hostsim.plot import MATPLOTLIB_HINT, have_matplotlib

        if not have_matplotlib():
            raise UsageError(MATPLOTLIB_HINT)
    scenario = SCENARIOS[args.scenario]()
    duration = args.duration if args.duration is not None else scenario.default_duration_s
    push = None
    if not args.no_push:
        force = compare.PUSH_FORCE_N if args.push_force is None else args.push_force
        push = compare.disturbance(duration, force)
    seeds = list(range(args.seeds))
    total = compare.total_simulated_s(args.tracker, len(seeds), duration)
    progress = None
    bar = simulated_seconds_bar(total, not args.no_progress)
    if bar is not None:

        def progress(done_s: float) -> None:
            bar.update(done_s - bar.n)

    try:
        result = compare.run_comparison(
            args.scenario, args.plant, args.tracker, seeds, duration, push, progress
        )
    finally:
        if bar is not None:
            bar.close()
    out = result.as_dict()
    if args.plot:
        from hostsim.compare_plot import plot_comparison

        out["plots"] = plot_comparison(result, args.plot)
    if args.json:
        print(json.dumps(out, sort_keys=True, allow_nan=False))
    else:
        print(format_table(out))
    sys.stdout.flush()
    failed = [
        "%s: %s" % (name, reason)
        for name, entry in out["strategies"].items()
        if entry.get("same_run_as") is None
        for reason in entry["stop_reasons"]
    ]
    for line in failed:
        print("exohil: compare: run stopped: %s" % line, file=sys.stderr)
    return 1 if failed else 0


def format_table(out: dict) -> str:
    lines = [
        "exohil compare: scenario %s, %s plant, %s friction, tracker %s, seeds %s, %g s each"
        % (
            out["scenario"],
            out["plant"],
            out["friction"],
            out["tracker"],
            ",".join(str(s) for s in out["seeds"]),
            out["duration_s"],
        ),
        "disturbance: %s" % (out["disturbance"] or "none"),
        "errors in mm: tracking e = reference - plant (worst rod's RMS, largest of any rod); "
        "sync12 = e1 - e2; meandev = e_i - mean e",
        "",
    ]
    head = ["%-28s" % "combination"] + ["%11s" % title for _, title, _ in COLUMNS]
    lines.append(" ".join(head))
    for name, entry in out["strategies"].items():
        label = entry["tracker"]
        if name == "pd_baseline":
            label = "pd_baseline"
        elif "+" not in label:
            label += "+parallel"
        cells = ["%-28s" % label]
        for key, _, fmt in COLUMNS:
            value = entry[key]
            if value is None or (isinstance(value, float) and math.isnan(value)):
                cells.append("%11s" % "-")
            else:
                cells.append("%11s" % (fmt % value))
        lines.append(" ".join(cells))
    lines.append("")
    lines.append("ranked by sync12 rms: " + (" < ".join(out["ranking_by_rms_sync_error"]) or "-"))
    if "plots" in out:
        lines.append("plots: " + ", ".join(out["plots"]))
    return "\n".join(lines)
