"""`exohil run --realtime`: both sides in real time, as two processes on one bus.

The bus is the one the bus options (or python-can's CAN_* variables or config file) name;
if none does, a private hub (socketcand protocol) on a free loopback port. The summary
names the bus and gives the statistics (hostsim/realtime/stats.py); --json prints one
object with them under `realtime`. Options the lockstep runner alone has (--fault,
--record, --plot, --mirror, the coupled plant's parameters) are refused here.

Exit status: 0 the run went to its end and the controller tracked; 1 it did not (one line
each on stderr: a side that failed, the controller never tracking or ending FAILED or
STOPPED); 2 a bad argument; 130 interrupted (the drives quick stopped, the log closed).
"""

import json
import sys

from hostsim import busopts
from hostsim.cli import verdict as cli_verdict
from hostsim.cli.node import set_priority
from hostsim.scenario import SCENARIOS

LOCKSTEP_ONLY = (
    ("fault", "--fault"),
    ("record", "--record"),
    ("plot", "--plot"),
    ("mirror", "--mirror"),
    ("muscle_share", "--muscle-share"),
    ("strap_stiffness", "--strap-stiffness"),
)


def cmd_run_realtime(args) -> int:
    from hostsim.cli.main import UsageError
    from hostsim.realtime.log import WallClockLog
    from hostsim.realtime.orchestrate import run_realtime

    for attr, option in LOCKSTEP_ONLY:
        if getattr(args, attr, None) not in (None, [], ()):
            raise UsageError(f"{option} is for lockstep runs, not --realtime")
    scenario = SCENARIOS[args.scenario]()
    duration = args.duration if args.duration is not None else scenario.default_duration_s
    try:
        config = busopts.config_from_args(args, bitrate=args.bitrate)
        busopts.check_shared(config)
    except busopts.BusOptionError as exc:
        if busopts.bus_requested(args) or "no bus interface" not in str(exc):
            raise UsageError(str(exc)) from None
        config = None  # nothing names a bus: a private hub
    set_priority(args.rt_priority)
    side_argv = ["--seed", str(args.seed), "--scenario", args.scenario]
    side_argv += ["--plant", args.plant, "--friction", args.friction]
    if args.rt_priority is not None:
        side_argv += ["--rt-priority", str(args.rt_priority)]
    drives_argv = []
    if args.sync_timeout_cycles is not None:
        drives_argv = ["--sync-timeout-cycles", str(args.sync_timeout_cycles)]
    log = None
    if args.log:
        try:
            log = WallClockLog(args.log)
        except (OSError, ValueError) as exc:
            raise UsageError(f"cannot write log {args.log!r}: {exc}") from None
    try:
        result = run_realtime(
            config,
            side_argv,
            duration,
            log=log,
            bus_timeout_s=args.bus_timeout,
            allow_non_loopback=args.allow_non_loopback,
            drives_argv=drives_argv,
        )
    except busopts.BusOptionError as exc:
        raise UsageError(str(exc)) from None
    finally:
        if log is not None:
            log.close()
    result["scenario"] = scenario.name
    result["seed"] = args.seed
    if log is not None:
        result["log"] = {"path": args.log, "frames": log.frames, "timestamps": "wall clock"}
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(format_run(result))
    sys.stdout.flush()
    failures = problems(result, scenario)
    for line in failures:
        print(f"exohil: run failed: {line}", file=sys.stderr)
    if result["interrupted"]:
        return cli_verdict.EXIT_INTERRUPTED
    return cli_verdict.EXIT_RUN_FAILED if failures else cli_verdict.EXIT_OK


def problems(result: dict, scenario) -> list[str]:
    lines = list(result["problems"])
    controller = result["controller"]
    if controller is not None:
        phase = controller["phase"]
        reason = f": {controller['stop_reason']}" if controller["stop_reason"] else ""
        if controller["tracked_cycles"] == 0:
            lines.append(f"the controller never tracked (it ended in {phase}){reason}")
        stop_asked = cli_verdict.asks_for_stop(scenario)
        if phase == "FAILED" or (phase == "STOPPED" and not stop_asked):
            lines.append(f"the controller ended {phase}{reason}")
    return lines


def format_run(result: dict) -> str:
    from hostsim.realtime.report import format_controller, format_drive, format_realtime

    lines = [
        "exohil run --realtime: scenario %s, seed %d, %.1f s on %s (wall %.1f s)%s"
        % (
            result["scenario"],
            result["seed"],
            result["duration_s"],
            result["bus"],
            result["wall_time_s"],
            ", interrupted" if result["interrupted"] else "",
        )
    ]
    if result["controller"] is not None:
        lines.append(format_controller(result["controller"]))
    lines.extend(format_drive(d) for d in result["drives"] or [])
    lines.extend(format_realtime(result["realtime"]))
    if "log" in result:
        lines.append("log: %(path)s (%(frames)d frames, wall-clock timestamps)" % result["log"])
    return "\n".join(lines)
