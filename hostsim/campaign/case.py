"""One campaign case run in-process in a worker, and its summary made one flat row.

A case is an `exohil run` argument list, parsed by the real `run` parser and turned into a
RunConfig by hostsim/cli/main.py's run_config: every run option is a campaign axis, and
`exohil run <args>` replays the case alone. `run_batch` runs a list of case payloads
(spec.Case.payload) and returns one row each; it never raises for a case: an exception is
a row with status "error", a run stopped by the per-case timeout one with "timeout".

Row columns: case_id, case_index, group, repeat, command, status (ok, run-failed, error,
timeout), error, problems (the `exohil run` verdict lines, "; "-joined), axis.<name> (the
case's labels), sample.<name>; the figures summary.py ranks (detect_ms_max, safe_ms_max,
undetected, tracking_error_mm_max, tracking_error_mm_rms, peak_force_N_max); then the
`exohil run --json` object flattened with dots: rods.<rod>.<key>, injected.<i>.<key>,
controller.stop_categories.<i>; its event list `faults` is kept as JSON text. Times in s
unless named _ms; lengths mm; forces N. MACHINE_COLUMNS depend on the machine and load,
not on the case (wall times, costs, worker pid and memory).
"""

import json
import os
import threading
import time

MACHINE_COLUMNS = (
    "wall_time_s",
    "realtime_factor",
    "cost_us_per_cycle.",
    "case_wall_s",
    "worker.",
)

_PARSER = None


def run_options() -> set:
    """Every option string `exohil run` takes."""
    return set(_run_parser()._option_string_actions)


def _run_parser():
    global _PARSER
    if _PARSER is None:
        from hostsim.cli.main import run_parser

        _PARSER = run_parser()
    return _PARSER


def parse_case(args: list[str]):
    """The case's argparse Namespace, scenario and RunConfig (UsageError if `exohil run`
    would refuse the arguments)."""
    from hostsim.cli.main import run_config

    ns = _run_parser().parse_args(args)
    scenario, config = run_config(ns)
    return ns, scenario, config


def is_machine_column(name: str) -> bool:
    return any(name == c or (c.endswith(".") and name.startswith(c)) for c in MACHINE_COLUMNS)


def run_batch(payloads: list[dict], timeout_s: float | None = None) -> list[dict]:
    if payloads:
        warm_up()
    return [run_one(p, timeout_s) for p in payloads]


_WARM = False


def warm_up() -> None:
    """Once per worker process: build (not run) one system, so that the modules the runner
    imports on first use (scipy's, about 1.5 s) are loaded before the first case's clock
    starts; case_wall_s is then the case's own time."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    from hostsim.runner import LockstepRunner

    _, scenario, config = parse_case(["--duration", "0.002"])
    LockstepRunner(scenario, config)


def run_one(payload: dict, timeout_s: float | None = None) -> dict:
    row = {
        "case_id": payload["case_id"],
        "case_index": payload["case_index"],
        "group": payload["group"],
        "repeat": payload["repeat"],
        "command": "exohil run " + _join(payload["args"]),
    }
    row.update({f"axis.{k}": v for k, v in payload["axes"].items()})
    row.update({f"sample.{k}": v for k, v in payload["samples"].items()})
    t0 = time.perf_counter()
    try:
        row.update(_run(payload["args"], timeout_s))
    except Exception as exc:  # a case's crash is a finding: its row says what it was
        row.update(status="error", error=f"{type(exc).__name__}: {exc}".splitlines()[0])
    except SystemExit as exc:  # argparse's own exit (never for a checked campaign)
        row.update(status="error", error=f"exit {exc.code}")
    row["case_wall_s"] = time.perf_counter() - t0
    row["worker.pid"] = os.getpid()
    row["worker.rss_MB"] = _rss_mb()
    return row


def _run(args: list[str], timeout_s: float | None) -> dict:
    from hostsim.cli import verdict
    from hostsim.runner import LockstepRunner

    _, scenario, config = parse_case(args)
    runner = LockstepRunner(scenario, config)
    timer = None
    if timeout_s is not None:
        timer = threading.Timer(timeout_s, runner.request_stop)
        timer.daemon = True
        timer.start()
    try:
        result = runner.run().as_dict()
    finally:
        if timer is not None:
            timer.cancel()
    out = {"status": "ok", "error": None, "problems": None}
    if result["interrupted"]:
        out.update(status="timeout", error=f"timed out after {timeout_s:g} s (wall clock)")
    else:
        lines = verdict.problems(result, scenario)
        if lines:
            out.update(status="run-failed", problems="; ".join(lines))
    out.update(figures(result))
    out.update(flatten(result))
    return out


def figures(result: dict) -> dict:
    """The figures a campaign ranks by, from one run's summary (None: not applicable)."""
    injected = result.get("injected") or []
    detect = [
        1e3 * (f["t_detect_s"] - f["t_inject_s"])
        for f in injected
        if f.get("detected") and f["t_inject_s"] is not None
    ]
    safe = [
        1e3 * (f["t_safe_s"] - f["t_inject_s"])
        for f in injected
        if f.get("t_safe_s") is not None and f["t_inject_s"] is not None
    ]
    rods = result["rods"]
    errs = [r["max_error_mm"] for r in rods if r["max_error_mm"] is not None]
    rms = [r["rms_error_mm"] for r in rods if r["rms_error_mm"] is not None]
    return {
        "detect_ms_max": max(detect) if detect else None,
        "safe_ms_max": max(safe) if safe else None,
        "undetected": sum(1 for f in injected if f["t_inject_s"] is not None and not f["detected"]),
        "tracking_error_mm_max": max(errs) if errs else None,
        "tracking_error_mm_rms": max(rms) if rms else None,
        "peak_force_N_max": max(r["peak_force_N"] for r in rods),
    }


def flatten(result: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in result.items():
        name = prefix + key
        if key == "faults" and not prefix:
            out[name] = json.dumps(value, sort_keys=True)
        elif isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, list):
            for i, item in enumerate(value):
                tag = item.get("rod", i) if isinstance(item, dict) else i
                if isinstance(item, dict):
                    rest = {k: v for k, v in item.items() if k != "rod"}
                    out.update(flatten(rest, f"{name}.{tag}."))
                else:
                    out[f"{name}.{tag}"] = item
        else:
            out[name] = value
    return out


def _join(args) -> str:
    import shlex

    return shlex.join(args)


def _rss_mb() -> float | None:
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):  # not Linux
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
