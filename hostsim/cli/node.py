"""`exohil node controller|drives`: one side of a real-time run on a python-can bus.

    exohil node controller|drives [bus options] [--duration S] [--json] [--log FILE]
                                  [--scenario NAME] [--seed N] [--plant P] [--friction F]
                                  [--sync-timeout-cycles N]

The controller side runs the firmware's controller; the drives side the four emulated
CiA 402 drives and the plant (hostsim/realtime/side.py). Without bus options (nor CAN_*
variables, nor ~/.canrc) the bus is `exohil hub`'s default, socketcand channel exohil on
127.0.0.1:29536. Runs for --duration, or until SIGINT/SIGTERM (the drives then quick stop),
and prints its summary (JSON with --json, the statistics under `realtime`).

`--control-pipe` (used by `exohil run --realtime`) adds a line protocol on stdin/stdout:
the side prints {"ready": true} once on the bus, stops at a line `stop` on stdin and keeps
receiving until stdin closes, then prints its result as one JSON line.
Exit status: 0 the side ran to its end; 1 the bus failed; 2 a bad argument; 130 a signal.
"""

import argparse
import json
import signal
import sys
import threading

from hostsim import busopts
from hostsim.cli import args as cli_args
from hostsim.realtime import ROLES
from hostsim.scenario import DEFAULT_SCENARIO, SCENARIOS
from hostsim.system import FRICTIONS, PLANTS, RunConfig


def register(sub) -> None:
    p = sub.add_parser(
        "node",
        help="run the controller, or the drives and plant, in real time on a CAN bus",
        description="Run one side of the system in real time on a python-can bus "
        "(docs/realtime.md).",
    )
    p.add_argument("role", choices=ROLES, help="which side to run")
    add_side_arguments(p)
    busopts.add_bus_arguments(p)
    p.add_argument("--control-pipe", action="store_true", help=argparse.SUPPRESS)
    # the bus as the orchestrator resolved it (JSON of can.Bus's arguments)
    p.add_argument("--bus-json", default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_node)


def add_side_arguments(p) -> None:
    """Options both `node` and `run --realtime` pass to a side (run has its own
    --duration, --seed, --scenario, --plant, --friction, --json and --log)."""
    p.add_argument(
        "--duration",
        type=cli_args.seconds,
        default=None,
        metavar="S",
        help="seconds to run (default: until SIGINT/SIGTERM)",
    )
    p.add_argument("--seed", type=cli_args.seed, default=0, metavar="N", help="seed (0)")
    p.add_argument(
        "--scenario",
        choices=sorted(SCENARIOS),
        default=DEFAULT_SCENARIO,
        help=f"the scenario whose reference the controller follows (default {DEFAULT_SCENARIO})",
    )
    p.add_argument(
        "--plant",
        choices=PLANTS,
        default=RunConfig.plant,
        help="drives side: coupled (default) or independent rods",
    )
    p.add_argument(
        "--friction",
        choices=FRICTIONS,
        default=RunConfig.friction,
        help="drives side: shaft friction, lugre (default) or coulomb",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--log",
        default=None,
        metavar="FILE",
        help="write what this side sends and receives (.log, .asc, .blf, .trc, .csv), "
        "wall-clock timestamps",
    )
    add_watchdog_argument(p)
    add_priority_argument(p)


def add_priority_argument(p) -> None:
    p.add_argument(
        "--rt-priority",
        type=cli_args.integer_in("real-time priority", 1, 99),
        default=None,
        metavar="N",
        help="run under SCHED_FIFO at priority N (needs CAP_SYS_NICE or root; the loop "
        "sleeps between deadlines, so it never holds a core)",
    )


def set_priority(priority) -> None:
    """SCHED_FIFO for this process (threads started later inherit it), or UsageError."""
    import os

    from hostsim.cli.main import UsageError

    if priority is None:
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        raise UsageError(f"--rt-priority {priority}: {exc}") from None


def add_watchdog_argument(p) -> None:
    p.add_argument(
        "--sync-timeout-cycles",
        type=cli_args.integer_in("SYNC timeout", 1, 10000, "cycles"),
        default=None,
        metavar="N",
        help="drives: SYNC loss after N cycles without SYNC (default the drive's, 3); more "
        "tolerates a loaded host's scheduling hiccups",
    )


def run_config(args) -> RunConfig:
    import dataclasses

    from hostsim.drive.node import DriveConfig

    drive = DriveConfig()
    if args.sync_timeout_cycles is not None:
        drive = dataclasses.replace(drive, sync_timeout_cycles=args.sync_timeout_cycles)
    return RunConfig(
        duration_s=args.duration or 0.0,
        seed=args.seed,
        plant=args.plant,
        friction=args.friction,
        drive_config=drive,
    )


def cmd_node(args) -> int:
    from hostsim.cli.main import UsageError
    from hostsim.realtime.log import WallClockLog
    from hostsim.realtime.side import Side, SideOptions

    try:
        if args.bus_json:
            config = json.loads(args.bus_json)
            busopts.check_allowed(config, args.allow_non_loopback)
        else:
            config = busopts.config_from_args(args, default=busopts.HUB_DEFAULT)
        busopts.check_shared(config)
    except busopts.BusOptionError as exc:
        raise UsageError(str(exc)) from None
    log = None
    if args.log:
        try:
            log = WallClockLog(cli_args.output_file(args.log))
        except (ValueError, OSError, argparse.ArgumentTypeError) as exc:
            raise UsageError(f"cannot write log {args.log!r}: {exc}") from None
    try:
        bus = busopts.open_bus(config, args.bus_timeout)
    except busopts.BusOptionError as exc:
        if log is not None:
            log.close()
        raise UsageError(str(exc)) from None
    scenario = SCENARIOS[args.scenario]()
    side = Side(bus, run_config(args), scenario, SideOptions(args.role, args.duration))
    if log is not None:
        side.loop.taps.append(log.on_message)

    def on_signal(_signum, _frame):
        side.request_stop("signal")

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    pipe = _Pipe(side) if args.control_pipe else None
    # only now: a start-up (imports, building the system) under SCHED_FIFO would hold a
    # core from the other side's deadlines
    set_priority(args.rt_priority)
    try:
        result = side.run(
            ready=pipe.ready if pipe else None,
            wait_for_release=pipe.wait_for_release if pipe else None,
        )
    finally:
        bus.shutdown()
        if log is not None:
            log.close()
        for sig, old in previous.items():
            signal.signal(sig, old)
    result["bus"] = busopts.describe(config)
    if log is not None:
        result["log"] = {"path": args.log, "frames": log.frames}
    if args.json or pipe:
        print(json.dumps(result, sort_keys=True), flush=True)
    else:
        print(format_side(result), flush=True)
    if "bus_error" in result:
        print(f"exohil: node failed: bus: {result['bus_error']}", file=sys.stderr)
        return 1
    return 130 if result["stopped_by"] == "signal" else 0


class _Pipe:
    """The orchestrator's line protocol on stdin/stdout (see the module docstring)."""

    def __init__(self, side):
        self.side = side
        self.closed = threading.Event()
        threading.Thread(target=self._read, name="exohil-pipe", daemon=True).start()

    def _read(self) -> None:
        for line in sys.stdin:
            if line.strip() == "stop":
                self.side.request_stop("pipe")
        self.closed.set()
        self.side.request_stop("pipe")

    def ready(self) -> None:
        print(json.dumps({"ready": True, "role": self.side.role}), flush=True)

    def wait_for_release(self, drain) -> None:
        print(json.dumps({"quiesced": True, "role": self.side.role}), flush=True)
        while not self.closed.is_set():
            drain(0.05)


def format_side(result: dict) -> str:
    from hostsim.realtime.report import format_controller, format_drive, format_stats

    lines = [
        "exohil node %s on %s: %.2f s, stopped by %s"
        % (result["role"], result["bus"], result["wall_time_s"], result["stopped_by"])
    ]
    if result["role"] == "controller":
        lines.append(format_controller(result["controller"]))
    else:
        lines.extend(format_drive(d) for d in result["drives"])
    lines.extend(format_stats(result["stats"]))
    return "\n".join(lines)
