"""exohil's safety-testing API: write your own safety properties against the emulated plant.

    from hypothesis import given, settings
    import exohil.testing as xt

    @settings(max_examples=20, deadline=None)
    @given(xt.safety_cases(faults=xt.fault_specs(["encoder-freeze", "runaway"])))
    def test_my_property(case):
        outcome = xt.run_case(case)           # one lockstep run, the plant's truth sampled
        xt.check(outcome, xt.rods_within_stroke, xt.no_motion_after_stop)

A case is a complete, serialisable description of a run (`SafetyCase`: scenario or
generated motion, seed, plant parameters, fault specs as `exohil run --fault` takes them,
operator resets). `run_case` returns an `Outcome`: the run's `exohil run --json` summary
(with its `injected` list) and the plant's truth every millisecond: rod lengths (mm), rod
speeds (mm/s), rod forces (N), each power stage's mode, the controller's phase and stop.
`Session` advances a case step by step, for stateful tests.

`check(outcome, *invariants)` runs invariants and, when one fails, saves the case, its CAN
trace (candump .log) and its sampled truth under $EXOHIL_FAILURES (default
.exohil-failures/) in a folder named after the test, then re-raises with the path. When
Hypothesis shrinks a failure, the last example it runs is the minimal one, so the folder
ends up holding the minimal failing case; `replay(folder)` runs it again.

Stable names: the strategies `rod_moves`, `motions`, `plant_parameters`, `fault_specs`,
`safety_cases`; `SafetyCase`, `MotionSpec`, `RodMovesSpec`, `Session`, `Outcome`,
`run_case`, `replay`, `check`, `failure_dir`, `SafetyViolation`, the power stage modes
`STAGE_OFF`, `STAGE_TORQUE`, `STAGE_BRAKE` (Outcome.stage); the invariants `rods_within_stroke`,
`rod_forces_within`, `faults_detected`, `safe_after_faults`, `no_motion_after_stop`,
`no_run_while_cause_persists`, `check_all`. The strategies need Hypothesis (the `test`
extra); the rest does not.
"""

import os
import re

from hostsim.safety.harness import (
    STAGE_BRAKE,
    STAGE_OFF,
    STAGE_TORQUE,
    MotionSpec,
    Outcome,
    RodMovesSpec,
    SafetyCase,
    Session,
    replay,
    run_case,
)
from hostsim.safety.invariants import (
    SafetyViolation,
    check_all,
    faults_detected,
    no_motion_after_stop,
    no_run_while_cause_persists,
    rod_forces_within,
    rods_within_stroke,
    safe_after_faults,
)

# the strategies (_STRATEGIES) are attributes too, loaded on first use
__all__ = [
    "STAGE_BRAKE",
    "STAGE_OFF",
    "STAGE_TORQUE",
    "MotionSpec",
    "Outcome",
    "RodMovesSpec",
    "SafetyCase",
    "SafetyViolation",
    "Session",
    "check",
    "check_all",
    "failure_dir",
    "faults_detected",
    "no_motion_after_stop",
    "no_run_while_cause_persists",
    "replay",
    "rod_forces_within",
    "rods_within_stroke",
    "run_case",
    "safe_after_faults",
]

_STRATEGIES = ("rod_moves", "motions", "plant_parameters", "fault_specs", "safety_cases")


def __getattr__(name):
    if name in _STRATEGIES:  # Hypothesis is imported only by those who use the strategies
        from hostsim.safety import strategies

        return getattr(strategies, name)
    raise AttributeError("module 'exohil.testing' has no attribute %r" % name)


def failure_dir(name: str | None = None) -> str:
    """Where `check` saves failing cases: $EXOHIL_FAILURES or .exohil-failures, per test."""
    root = os.environ.get("EXOHIL_FAILURES", ".exohil-failures")
    if name is None:
        name = os.environ.get("PYTEST_CURRENT_TEST", "case").split(" ")[0]
    return os.path.join(root, re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "case")


def check(outcome: Outcome, *invariants, name: str | None = None) -> None:
    """Run each invariant on outcome (all of check_all's if none given); on a violation,
    save the outcome (case.json, trace.log, truth.csv) and raise with the folder named."""
    invariants = invariants or (check_all,)
    for invariant in invariants:
        try:
            invariant(outcome)
        except SafetyViolation as exc:
            folder = failure_dir(name)
            outcome.save(folder)
            message = "%s (case, trace and truth saved in %s)" % (exc, folder)
            raise SafetyViolation(message) from None
