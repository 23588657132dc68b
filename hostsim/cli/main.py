"""The `exohil` command line.

    exohil run [--duration S] [--seed N] [--log FILE] [--json] [--scenario NAME]
               [-b/--bitrate BPS] [--mirror [INTERFACE[:CHANNEL]]] [--sync NAME]
               [--realtime] [bus options]
    exohil node controller|drives [bus options] [--duration S] [--json]   (docs/realtime.md)
    exohil hub [--port P] [--host H --allow-non-loopback]
    exohil dump -o FILE.log|.asc|.blf|.trc|.csv [--format F] [--scenario boot|nominal|fault]
    exohil budget [--rate HZ] [--bitrate BPS] [--fd --data-bitrate BPS] [--json]
    exohil ik ALPHA BETA GAMMA [--json]      exohil fk L1 L2 L3 L4 [--json]
    exohil protocol dbc|eds|doc [-o FILE]
    exohil firmware build -o DIR
    exohil scenarios [--json]
    exohil faults [--json]                   (run --fault SPEC, repeatable: docs/faults.md)
    exohil check TRACE [--nodes 1-4] [--json] [--report FILE.md]   (docs/check.md)
    exohil replay TRACE --as controller|drives [--json]            (docs/check.md)
    exohil campaign FILE.toml [--workers N] [--scheduler local-dask|tcp://H:P] [-o RESULTS] ...
    exohil bench [--quick] [--json] [-o FILE] (speed benchmarks: docs/bench.md)
    exohil compare [--scenario NAME] [--plant P] [--seeds N] [--tracker T] [--plot DIR] [--json]

Exit status (docs/cli.md): 0 ok; 1 the command ran but its result failed a check (a run
that never tracked, ended FAILED or STOPPED unasked, or left the stroke; fk lengths that no
posture fits; ik/fk outside the stroke; a budget over its limit; a module mpy-cross
refused), one line each on stderr and the result printed anyway; 2 a bad argument or an
unusable environment, one line "exohil: error: ..."; 130 an interrupted run (Ctrl-C), which
still closes its log and prints its summary.

Each command imports what only it needs (python-can, scipy, cantools) when it runs, so
`--help`, `ik`, `budget` and `scenarios` start without them.
"""

import argparse
import contextlib
import dataclasses
import json
import signal
import sys

from hostsim import busopts
from hostsim.cli import args as cli_args
from hostsim.cli import bench as cli_bench
from hostsim.cli import budget as cli_budget
from hostsim.cli import campaign as cli_campaign
from hostsim.cli import check as cli_check
from hostsim.cli import compare as cli_compare
from hostsim.cli import dump as cli_dump
from hostsim.cli import faults as cli_faults
from hostsim.cli import firmware as cli_firmware
from hostsim.cli import geometry as cli_geometry
from hostsim.cli import hub as cli_hub
from hostsim.cli import node as cli_node
from hostsim.cli import output as cli_output
from hostsim.cli import plot as cli_plot
from hostsim.cli import protocol as cli_protocol
from hostsim.cli import replay as cli_replay
from hostsim.cli import scenarios as cli_scenarios
from hostsim.cli import verdict as cli_verdict
from hostsim.cli.progress import simulated_seconds_bar
from hostsim.plant.coupled import CoupledParams, StrapParams, TrunkParams
from hostsim.report import format_summary
from hostsim.scenario import DEFAULT_SCENARIO, SCENARIOS
from hostsim.sync_design import STRATEGIES
from hostsim.system import FRICTIONS, PLANTS, RunConfig
from hostsim.trackers import TRACKERS

EXIT_USAGE = cli_verdict.EXIT_USAGE
EXIT_INTERRUPTED = cli_verdict.EXIT_INTERRUPTED


RUN_EPILOG = f"""\
exit status (docs/cli.md):
  {cli_verdict.EXIT_OK}    the run completed and passed its checks
  {cli_verdict.EXIT_RUN_FAILED}    the run completed but failed a check, one line each on stderr
       ("exohil: run failed: ..."): the controller never tracked, ended FAILED, or ended
       STOPPED in a scenario without a drive fault and with no --fault injected, or a rod
       left 165..335 mm; an injected fault that nothing detected is not by itself a failure
       (its `injected` entry says detected: false)
  {cli_verdict.EXIT_USAGE}    bad argument or unusable environment, one line on stderr; nothing ran
  {cli_verdict.EXIT_INTERRUPTED}  interrupted (Ctrl-C, SIGTERM): the log is closed, the summary
       printed
The summary (table or JSON) is printed in every case but usage errors."""


class UsageError(Exception):
    pass


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2."""

    def error(self, message):
        raise UsageError(message)


def _log_path(text: str) -> str:
    from hostsim.canio import check_log_path  # python-can: imported by the commands using it

    try:
        check_log_path(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return cli_args.output_file(text)


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="exohil",
        description="Hardware-in-the-loop emulation of a four-pushrod exoskeleton's controls.",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", parser_class=OneLineParser)
    run = sub.add_parser(
        "run",
        help="run a scenario in lockstep virtual time",
        description="Run a scenario in lockstep virtual time and print its summary (a table, "
        "or one JSON object with --json).",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument(
        "--duration",
        type=cli_args.seconds,
        default=None,
        metavar="S",
        help="simulated seconds (default: the scenario's; lumbar 25 s)",
    )
    run.add_argument(
        "--seed",
        type=cli_args.seed,
        default=0,
        metavar="N",
        help="seed of every random process (default 0)",
    )
    run.add_argument(
        "--log",
        type=_log_path,
        default=None,
        metavar="FILE",
        help="write every frame through python-can (.log candump, .asc, .blf, .trc, .csv)",
    )
    run.add_argument(
        "--record",
        type=cli_plot.record_path,
        default=None,
        metavar="FILE",
        help="write one row per control cycle (references, rod lengths, forces, torques, "
        "drive states, posture, SYNC period, faults) to FILE.csv or FILE.parquet "
        "(docs/records.md)",
    )
    run.add_argument(
        "--plot",
        type=cli_plot.run_picture_path,
        default=None,
        metavar="FILE",
        help="at the end, plot the run's record on one page to FILE.png (needs matplotlib)",
    )
    run.add_argument(
        "--json", action="store_true", help="print one JSON object instead of the table"
    )
    run.add_argument(
        "--scenario",
        choices=sorted(SCENARIOS),
        default=DEFAULT_SCENARIO,
        help=f"what the system is asked to do (default {DEFAULT_SCENARIO}); "
        "`exohil scenarios` describes each",
    )
    run.add_argument(
        "-b",
        "--bitrate",
        type=cli_args.bitrate,
        default=1_000_000,
        metavar="BPS",
        help=f"CAN bitrate in bit/s, {cli_args.MIN_BITRATE}..{cli_args.MAX_BITRATE} "
        "(default 1000000); at 400000 and below the cycle's frames do not fit and the run fails",
    )
    run.add_argument(
        "--plant",
        choices=PLANTS,
        default=RunConfig.plant,
        help="rods coupled through the wearer's trunk (default), or independent rods "
        "with equivalent loads",
    )
    run.add_argument(
        "--muscle-share",
        type=cli_args.fraction("muscle share"),
        default=None,
        metavar="X",
        help="coupled plant: share of the trunk's gravity moment the wearer holds (%g)"
        % TrunkParams().muscle_share,
    )
    run.add_argument(
        "--strap-stiffness",
        type=cli_args.positive_number("strap stiffness", "N/m", 1e8),
        default=None,
        metavar="N_PER_M",
        help="coupled plant: stiffness of each rod-to-trunk strap (%g)"
        % StrapParams().stiffness_N_per_m,
    )
    run.add_argument(
        "--tracker",
        choices=TRACKERS,
        default=RunConfig.tracker,
        help="position tracker: parallel PD (default) or robust adaptive integral "
        "backstepping (docs/control.md)",
    )
    run.add_argument(
        "--friction",
        choices=FRICTIONS,
        default=RunConfig.friction,
        help="shaft friction: Coulomb + viscous, or modified LuGre with drift",
    )
    run.add_argument(
        "--sync",
        choices=STRATEGIES,
        default=RunConfig.sync,
        help="synchronisation of the four rods added to the tracker (default parallel: "
        "none; docs/synchronisation.md)",
    )
    run.add_argument(
        "--fault",
        type=cli_faults.fault_spec,
        action="append",
        default=[],
        metavar="SPEC",
        help="inject a fault, KIND[:TARGET]@TIME[+DURATION][:VALUE], e.g. drop:0x182@3s+300ms "
        "or push:2@3s+500ms:400N (repeatable; `exohil faults` lists the kinds)",
    )
    run.add_argument(
        "--mirror",
        nargs="?",
        const="",
        default=None,
        metavar="INTERFACE[:CHANNEL]",
        help="also send every frame to a python-can bus: the one the bus options name, or "
        "INTERFACE[:CHANNEL] (e.g. socketcand with --bus-kwargs host=127.0.0.1 port=N)",
    )
    run.add_argument(
        "--realtime",
        action="store_true",
        help="run in real time as two processes (controller; drives and plant) over the bus "
        "options' bus, or a private hub on loopback (docs/realtime.md)",
    )
    busopts.add_bus_arguments(run, bitrate=False)
    cli_node.add_watchdog_argument(run)
    cli_node.add_priority_argument(run)
    run.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (it shows on stderr after 1 s, only on a terminal)",
    )
    run.set_defaults(func=cmd_run)
    cli_dump.register(sub)
    cli_budget.register(sub)
    cli_geometry.register(sub)
    cli_protocol.register(sub)
    cli_firmware.register(sub)
    cli_plot.register(sub)
    cli_scenarios.register(sub)
    cli_faults.register(sub)
    cli_check.register(sub)
    cli_replay.register(sub)
    cli_campaign.register(sub)
    cli_bench.register(sub)
    cli_compare.register(sub)
    cli_hub.register(sub)
    cli_node.register(sub)
    return parser


def _open_mirror(args):
    """The --mirror bus: INTERFACE[:CHANNEL] if given, else the bus options' bus; through
    the network allow-list and opened with a timeout (hostsim/busopts.py)."""
    spec = args.mirror
    if spec:
        interface, _, channel = spec.partition(":")
        if not interface:
            raise UsageError(f"--mirror needs INTERFACE[:CHANNEL], got {spec!r}")
        if args.interface or args.channel:
            raise UsageError("give the mirror's bus as --mirror INTERFACE[:CHANNEL] or as -i/-c")
        args.interface, args.channel = interface, channel or None
    try:
        config = busopts.config_from_args(args, bitrate=args.bitrate)
        return config, busopts.open_bus(config, args.bus_timeout)
    except busopts.BusOptionError as exc:
        raise UsageError(f"--mirror: {exc}") from None


@contextlib.contextmanager
def _graceful_stop(runner):
    """First SIGINT/SIGTERM asks the runner to stop cleanly (the log stays whole); a second
    SIGINT interrupts at once."""

    def handler(signum, _frame):
        runner.request_stop()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_config(args):
    """The scenario and RunConfig that `run`'s parsed arguments ask for (UsageError if they
    do not fit together); `exohil campaign` builds each case with it."""
    scenario = SCENARIOS[args.scenario]()
    duration = args.duration if args.duration is not None else scenario.default_duration_s
    coupled = None
    if args.muscle_share is not None or args.strap_stiffness is not None:
        if args.plant != "coupled":
            raise UsageError("--muscle-share and --strap-stiffness apply to --plant coupled")
        defaults = CoupledParams()
        coupled = dataclasses.replace(
            defaults,
            trunk=dataclasses.replace(
                defaults.trunk,
                muscle_share=(
                    defaults.trunk.muscle_share if args.muscle_share is None else args.muscle_share
                ),
            ),
            strap=dataclasses.replace(
                defaults.strap,
                stiffness_N_per_m=(
                    defaults.strap.stiffness_N_per_m
                    if args.strap_stiffness is None
                    else args.strap_stiffness
                ),
            ),
        )
    config = RunConfig(
        duration_s=duration,
        seed=args.seed,
        bitrate=args.bitrate,
        plant=args.plant,
        friction=args.friction,
        tracker=args.tracker,
        coupled=coupled,
        faults=tuple(args.fault),
        sync=args.sync,
    )
    return scenario, config


def run_parser() -> argparse.ArgumentParser:
    """The `run` sub-parser itself: every `exohil run` option, as `exohil campaign` parses
    a case's argument list."""
    parser = build_parser()
    return next(
        a.choices["run"] for a in parser._actions if isinstance(a, argparse._SubParsersAction)
    )


def cmd_run(args) -> int:
    if args.realtime:
        from hostsim.cli import realtime as cli_realtime

        return cli_realtime.cmd_run_realtime(args)
    if args.mirror is None and busopts.bus_requested(args):
        raise UsageError("bus options need --mirror (lockstep) or --realtime")
    from hostsim.runner import LockstepRunner

    scenario, config = run_config(args)
    duration = config.duration_s
    try:
        runner = LockstepRunner(scenario, config)
    except ValueError as exc:  # a fault the chosen plant cannot take (push-trunk, independent)
        raise UsageError(str(exc)) from None
    mirror_config, mirror_bus = _open_mirror(args) if args.mirror is not None else (None, None)
    mirror = None
    logger = None
    bar = None
    record, record_dir = _open_record(args, runner)
    try:
        if args.log:
            from hostsim.canio import FrameLogger  # python-can: only for a log or a mirror

            try:
                logger = FrameLogger(args.log)
            except OSError as exc:
                raise UsageError(f"cannot write log {args.log!r}: {exc.strerror}") from None
            except (NotImplementedError, ValueError) as exc:  # a writer python-can lacks
                raise UsageError(f"cannot write log {args.log!r}: {exc}") from None
            runner.add_listener(logger)
        if mirror_bus is not None:
            from hostsim.canio import BusMirror

            mirror = BusMirror(mirror_bus)
            runner.add_listener(mirror)
        progress = None
        bar = simulated_seconds_bar(duration, not args.no_progress)
        if bar is not None:

            def progress(t_us: int) -> None:
                bar.update(t_us / 1e6 - bar.n)

        with _graceful_stop(runner):
            result = runner.run(progress).as_dict()
    finally:
        if bar is not None:
            bar.close()
        if logger is not None:
            logger.close()
        if record is not None:
            record.close()
        if mirror_bus is not None:
            mirror_bus.shutdown()
    if args.log:
        result["log"] = {"path": args.log, "frames": logger.frames}
    if args.record:
        result["record"] = {"path": args.record, "cycles": record.rows}
    if mirror is not None:
        result["mirror"] = {
            "bus": busopts.describe(mirror_config),
            "frames": mirror.frames,
            "send_errors": mirror.errors,
        }
    if args.plot:
        _plot_run(record.path, args.plot, result, record_dir)
        result["plot"] = {"path": args.plot}
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(format_summary(result))
        if args.log:
            print("log: %s (%d frames)" % (args.log, logger.frames))
        if args.record:
            print("record: %s (%d cycles)" % (args.record, record.rows))
        if mirror is not None:
            line = "mirror: %(bus)s (%(frames)d frames, %(send_errors)d send errors)"
            print(line % result["mirror"])
        if args.plot:
            print("plot: %s" % args.plot)
    sys.stdout.flush()  # the summary first, then the verdict on stderr
    failures = cli_verdict.problems(result, scenario)
    for line in failures:
        print(f"exohil: run failed: {line}", file=sys.stderr)
    if result["interrupted"]:
        return EXIT_INTERRUPTED
    return cli_verdict.EXIT_RUN_FAILED if failures else cli_verdict.EXIT_OK


def _open_record(args, runner):
    """The --record probe (or, for --plot alone, one in a temporary folder), attached."""
    if not (args.record or args.plot):
        return None, None
    import tempfile

    from hostsim.record import CycleRecord

    record_dir = None
    path = args.record
    if path is None:
        record_dir = tempfile.TemporaryDirectory(prefix="exohil-record-")
        path = record_dir.name + "/record.csv"
    try:
        record = CycleRecord(path, runner.plant, runner.drives)
    except OSError as exc:
        raise UsageError(f"cannot write record {path!r}: {exc.strerror}") from None
    runner.add_probe(record)
    return record, record_dir


def _plot_run(record_path, picture, result, record_dir) -> None:
    from hostsim.plot import plot_record

    title = "exohil run: scenario %s, %s plant, %s friction, seed %d, %.3f s" % (
        result["scenario"],
        result["plant"],
        result["friction"],
        result["seed"],
        result["sim_time_s"],
    )
    try:
        plot_record(record_path, picture, title)
    finally:
        if record_dir is not None:
            record_dir.cleanup()


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            raise UsageError("a command is required: " + ", ".join(_commands(parser)))
        return cli_output.run_command(args.func, args)
    except UsageError as exc:
        print(f"exohil: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


class _VersionAction(argparse.Action):
    """--version, looking the version up only when asked (importlib.metadata is slow)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print("exohil " + _version())
        parser.exit()


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("exohil")
    except metadata.PackageNotFoundError:  # a source tree that is not installed
        return "0+unknown"


def _commands(parser: argparse.ArgumentParser) -> list[str]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return sorted(action.choices)
    return []


if __name__ == "__main__":
    sys.exit(main())
