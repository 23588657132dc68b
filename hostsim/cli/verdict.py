"""Whether a finished `exohil run` did what it was asked: the checks behind its exit status.

A run that completed its simulated time can still be meaningless; `problems()` names each
way, one line apiece, from the run's summary (RunResult.as_dict(), the JSON `exohil run
--json` prints) and its scenario:

- the controller never tracked: no control cycle in phase RUN (every rod's max_error_mm,
  which covers tracked cycles only, is null), e.g. set-up failed or the drives never
  reached OPERATION ENABLED;
- the controller ended FAILED (set-up failed: never asked for), or STOPPED when the
  scenario injects no drive fault (the `fault` scenario does, and recovers) and no fault
  of `run --fault` was injected (a stop is the reaction a fault asks for);
- a rod left its physical range, 165..335 mm (protocol/units.py), by more than the
  RANGE_TOLERANCE_MM its end-stop springs yield: the plant went where the hardware cannot.

No other rule looks at the injected faults: one that nothing detected is not a failure by
itself (a delayed TPDO2 or one late step may well go unnoticed, rightly), so it fails a run
only through these checks, e.g. a rod that left its range; its `injected` entry says
`detected: false` for scripts that demand detection.

hostsim/cli/main.py prints each line on stderr as "exohil: run failed: ..." and exits with
EXIT_RUN_FAILED; docs/cli.md lists the exit statuses. Lengths in mm.
"""

from hostsim.scenario import INJECT_FAULT
from protocol import units

EXIT_OK = 0
EXIT_RUN_FAILED = 1  # the run completed, but failed one of the checks below
EXIT_USAGE = 2  # a bad argument or an unusable environment: nothing was run
EXIT_INTERRUPTED = 130  # SIGINT/SIGTERM: the run stopped early (128 + SIGINT)

ROD_MIN_MM = units.ROD_MIN_LENGTH_UM / 1000
ROD_MAX_MM = units.ROD_MAX_LENGTH_UM / 1000
# the plant's end stops are stiff springs (EndStopParams, 5e7 N/m): a rod pressed on a stop
# goes microns past it; 0.1 mm past means 5 kN on the stop, beyond anything the rods can push
RANGE_TOLERANCE_MM = 0.1


def asks_for_stop(scenario) -> bool:
    """True if the scenario injects a drive fault, after which the controller stops."""
    return any(event.action == INJECT_FAULT for event in scenario.events)


def faults_injected(result: dict) -> bool:
    """True if a fault of `run --fault` took effect during the run."""
    return any(item["t_inject_s"] is not None for item in result.get("injected") or ())


def problems(result: dict, scenario) -> list[str]:
    """One line per failed check (empty: the run is good)."""
    lines = []
    phase = result["controller_phase"]
    stop_asked = asks_for_stop(scenario) or faults_injected(result)
    if all(rod["max_error_mm"] is None for rod in result["rods"]):
        lines.append(
            f"the controller never tracked (no cycle in phase RUN; it ended in {phase})"
            + _reason(result)
        )
    if phase == "FAILED" or (phase == "STOPPED" and not stop_asked):
        lines.append(
            f"the controller ended {phase}, which scenario {scenario.name} does not ask for"
            + _reason(result)
        )
    for rod in result["rods"]:
        lo, hi = rod["min_length_mm"], rod["max_length_mm"]
        if lo < ROD_MIN_MM - RANGE_TOLERANCE_MM or hi > ROD_MAX_MM + RANGE_TOLERANCE_MM:
            lines.append(
                f"rod {rod['rod']} left its physical range {ROD_MIN_MM:g}..{ROD_MAX_MM:g} mm "
                f"(it went over {lo:.3f}..{hi:.3f} mm)"
            )
    return lines


def _reason(result: dict) -> str:
    """The controller's stop reason, else the first fault of the run ('' if none)."""
    reason = result.get("controller", {}).get("stop_reason")
    if not reason and result.get("faults"):
        first = result["faults"][0]
        reason = f"first fault: {first['source']}, {first['text']}"
    return f"; {reason}" if reason else ""
