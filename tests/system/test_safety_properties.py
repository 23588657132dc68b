"""Safety properties over generated runs, checked in the plant (hostsim/safety, exohil.testing).

Each example is a lockstep run of a generated case: rod moves that aim beyond the stroke and
faster than the speed limit, posture motions beyond the range of motion, coupled-plant
parameters within their bounds, and injected faults. The invariants are the public ones of
exohil.testing; a failing case leaves its case, CAN trace and truth under .exohil-failures/.
Example counts: tests/safety_settings.py.
"""

import pytest
from hypothesis import HealthCheck, given, settings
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
