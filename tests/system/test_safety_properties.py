"""Safety properties over generated runs, checked in the plant (hostsim/safety, exohil.testing).

Each example is a lockstep run of a generated case: rod moves that aim beyond the stroke and
faster than the speed limit, posture motions beyond the range of motion, coupled-plant
parameters within their bounds, and injected faults. The invariants are the public ones of
exohil.testing; a failing case leaves its case, CAN trace and truth under .exohil-failures/.
Example counts: tests/safety_settings.py.

Faults: runaway and the other kinds a healthy supervisor must find however long they last
(position jumps, lost drives, a crashed controller, lost SYNC), on slow rod moves that keep
the controller running until the fault (fast ones stop on the speed limit first and leave
nothing to detect). `safe_after_faults` is left out on purpose: a rod whose torque is off
(category 0 on a runaway or a jump, 1 once at rest) is back-driven by the trunk until the
wearer's muscles and the held rods carry it, which with a weak wearer (muscle share 0.5) on
soft straps (10 kN/m) took more than 3 s (docs/safety.md, "Known limits");
`no_motion_after_stop` checks what the device itself does then.
"""

import pytest
from hypothesis import HealthCheck, example, given, settings
from safety_settings import SYSTEM_EXAMPLES

import exohil.testing as xt

pytestmark = pytest.mark.timeout(900)

SYSTEM = settings(
    max_examples=SYSTEM_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@SYSTEM
@given(xt.safety_cases(scenarios=xt.rod_moves(beyond_mm=25.0), resets=True))
def test_fast_moves_beyond_the_stroke_are_stopped_and_held(case):
    outcome = xt.run_case(case)
    xt.check(outcome, xt.rods_within_stroke, xt.rod_forces_within, xt.no_motion_after_stop)


# found by this property: a runaway while the rod's command was below the old fixed torque
# tolerance (100 per mille) went unseen until the loop had wound it up (54 ms here, 616 ms
# in another case); the torque check's floor finds it at the first TPDO2 (14 ms)
LOW_TORQUE_RUNAWAY = xt.SafetyCase(
    scenario=xt.RodMovesSpec(
        (
            ((2.6, 268.0),),
            ((2.55, 267.0),),
            ((3.7, 268.0), (3.9, 248.0), (2.8, 281.0)),
            ((3.45, 322.0),),
        )
    ),
    duration_s=1.6,
    seed=11408,
    faults=("runaway:1@1.184s+410ms",),
    strap_stiffness_N_per_m=26000.0,
    muscle_share=0.85,
)
FAULT_KINDS = ["runaway", "encoder-jump", "power-loss", "bus-off", "controller-crash", "sync-loss"]


@SYSTEM
@given(
    xt.safety_cases(
        scenarios=xt.rod_moves(beyond_mm=5.0, move_s=(2.0, 4.0)),
        faults=xt.fault_specs(FAULT_KINDS, start_s=(0.5, 1.2)),
        duration_s=1.6,
        resets=False,
    )
)
@example(LOW_TORQUE_RUNAWAY)
def test_faults_are_detected_in_time_and_the_rods_stay_within_their_limits(case):
    outcome = xt.run_case(case)
    xt.check(
        outcome,
        xt.faults_detected,
        xt.rods_within_stroke,
        xt.rod_forces_within,
        xt.no_motion_after_stop,
    )
