"""Stateful safety test: a lockstep system driven through time, injected faults (sensor,
runaway, lost feedback) and operator resets, with the safety invariants checked in the plant
after every step (Hypothesis RuleBasedStateMachine over exohil.testing.Session).

Invariants, on the plant's truth:
- the rods stay within the hard stroke widened by the stopping distance, forces within the
  supervisor's limit plus the reaction margin;
- once stopped and at rest, no drive produces torque and no held rod moves, until a reset;
- while a fault's cause persists, the controller does not stay in RUN longer than that
  fault's detection bound (a reset while it persists is refused, or the fault is found
  again within its bound once the rods move).
Faults go in as `exohil run --fault` specs with their times, so a failing sequence shrinks
to a case that `exohil.testing.replay` runs again; its case, CAN trace and truth are saved
under .exohil-failures/stateful-supervisor.
"""

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule
from safety_settings import STATEFUL_EXAMPLES

import exohil.testing as xt
from hostsim.faults import parse_spec

pytestmark = pytest.mark.timeout(900)

NAME = "stateful-supervisor"
# kind -> (spec without target and time, detection bound in s: the hazard table's targets)
FAULTS = {
    "encoder-freeze": ("encoder-freeze:{rod}", 0.150),
    "encoder-jump": ("encoder-jump:{rod}:5mm", 0.150),
    "loadcell-stuck": ("loadcell-stuck:{rod}", 0.150),
    "loadcell-offset": ("loadcell-offset:{rod}:200N", 0.150),
    "runaway": ("runaway:{rod}", 0.050),
    "lost-feedback": ("drop:0x18{rod}", 0.050),
}


class SupervisedSystem(RuleBasedStateMachine):
    @initialize(
        seed=st.integers(0, 255),
        scenario=st.sampled_from(("rod-exercise", "lumbar")),
        plant=st.sampled_from(("coupled", "independent")),
    )
    def start(self, seed, scenario, plant):
        case = xt.SafetyCase(scenario=scenario, duration_s=600.0, seed=seed, plant=plant)
        self.session = xt.Session(case)
        self.session.advance_to(0.4)  # boot, set-up, enable: the controller runs
        self.causes = []  # (spec, bound_s)

    def _active(self):
        now_us = self.session.runner.now_us
        return [
            (spec, bound)
            for spec, bound in self.causes
            if spec.t_us <= now_us and (spec.end_us is None or now_us < spec.end_us)
        ]

    # -- rules ---------------------------------------------------------------------------
    @rule(ms=st.integers(10, 300))
    def run(self, ms):
        self.session.advance_to(self.session.now_s + ms * 1e-3)

    @precondition(lambda self: not self._active())
    @rule(
        kind=st.sampled_from(sorted(FAULTS)),
        rod=st.integers(1, 4),
        duration_ms=st.one_of(st.none(), st.integers(20, 600)),
    )
    def inject(self, kind, rod, duration_ms):
        template, bound = FAULTS[kind]
        spec = template.format(rod=rod)
        if duration_ms is not None:  # KIND:TARGET+DURATION[:VALUE]
            base = spec.split(":")
            spec = ":".join(base[:2]) + "+%dms" % duration_ms + "".join(":" + v for v in base[2:])
        self.causes.append((parse_spec(self.session.inject(spec)), bound))

    @rule()
    def reset(self):
        self.session.request_reset()

    # -- invariants ----------------------------------------------------------------------
    @invariant()
    def plant_within_limits(self):
        outcome = self.session.outcome()
        xt.check(outcome, xt.rods_within_stroke, xt.rod_forces_within, name=NAME)
        xt.check(outcome, xt.no_motion_after_stop, name=NAME)

    @invariant()
    def a_persisting_cause_does_not_keep_running(self):
        phases = self.session.outcome().phase
        if not phases or phases[-1] != "RUN":
            return
        run_samples = 0
        for phase in reversed(phases):
            if phase != "RUN":
                break
            run_samples += 1
        run_since_s = self.session.now_s - (run_samples - 1) * self.session.case.sample_us * 1e-6
        for spec, bound in self._active():
            since_s = max(spec.t_us * 1e-6, run_since_s)
            if self.session.now_s - since_s > bound:
                outcome = self.session.outcome()
                folder = xt.failure_dir(NAME)
                outcome.save(folder)
                raise xt.SafetyViolation(
                    "%s active and the controller in RUN for %.0f ms (bound %.0f ms; saved in %s)"
                    % (spec.text, (self.session.now_s - since_s) * 1e3, bound * 1e3, folder)
                )


SupervisedSystem.TestCase.settings = settings(
    max_examples=STATEFUL_EXAMPLES,
    stateful_step_count=10,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
test_supervised_system = SupervisedSystem.TestCase
