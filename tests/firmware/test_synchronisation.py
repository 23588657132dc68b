"""Synchronisation strategies (firmware/synchronisation.py): zero gains are parallel, the
fixed-point laws match their float twin, the couplings act in the synchronising direction,
and the laws are bit-exact on MicroPython."""

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mpy_parity import assert_script_parity

from firmware import synchronisation as fsync
from firmware.cycle import RodMeasurements, RodReferences
from firmware.rod_control import ParallelPd
from hostsim.sync_design import STRATEGIES, design_sync
from hostsim.tuning import design_for_plant, design_pd
from hostsim.twins.synchronisation import sync_torques_permille, tolerance_permille

PD_DESIGN = design_for_plant("coupled")
PD = design_pd(None, PD_DESIGN)
COUPLINGS = [s for s in STRATEGIES if s != "parallel"]
PROPOSAL = "mean_deviation_coupling"
MM = 8192  # increments per mm (0.1220703125 um each)

position = st.integers(0, 170 * MM)
offset = st.integers(-5 * MM, 5 * MM)
speed = st.integers(-100 * MM, 100 * MM)


def _inputs(pos, d_pos, vel, d_vel, acc):
    meas, refs = RodMeasurements(), RodReferences()
    for rod in range(4):
        meas.position_inc[rod] = pos[rod]
        meas.velocity_inc_s[rod] = vel[rod]
        refs.ref_inc[rod] = pos[rod] + d_pos[rod]
        refs.vref_inc_s[rod] = vel[rod] + d_vel[rod]
        refs.aref_inc_s2[rod] = acc[rod]
    return meas, refs


four = st.lists
inputs = st.tuples(
    four(position, min_size=4, max_size=4),
    four(offset, min_size=4, max_size=4),
    four(speed, min_size=4, max_size=4),
    four(st.integers(-20 * MM, 20 * MM), min_size=4, max_size=4),
    four(st.integers(-2000 * MM, 2000 * MM), min_size=4, max_size=4),
)


def _design(name, **kw):
    return design_sync(name, None, PD_DESIGN, PD.torque_limit_permille, **kw)


@pytest.mark.parametrize("name", COUPLINGS)
@settings(max_examples=50)
@given(data=inputs)
def test_zero_gains_are_parallel_bit_for_bit(name, data):
    meas, refs = _inputs(*data)
    plain = ParallelPd(PD)
    wrapped = fsync.SynchronisedTrackerConfig(PD, _design(name, zero_gains=True)).new()
    assert wrapped.name == "pd+" + name
    wrapped.reset(meas)
    a, b = [0] * 4, [0] * 4
    plain.update(meas, refs, a)
    wrapped.update(meas, refs, b)
    assert a == b
    assert plain.saturated == wrapped.saturated
    assert wrapped.u_syn_permille == [0] * 4


@pytest.mark.parametrize("name", STRATEGIES)
@settings(max_examples=50)
@given(data=inputs)
def test_fixed_point_law_matches_its_float_twin(name, data):
    meas, refs = _inputs(*data)
    config = _design(name)
    law = config.new()
    out = [0] * 4
    law.update(meas, refs, out)
    e = [refs.ref_inc[r] - meas.position_inc[r] for r in range(4)]
    de = [refs.vref_inc_s[r] - meas.velocity_inc_s[r] for r in range(4)]
    twin = sync_torques_permille(config, e, de)
    bound = tolerance_permille(config)
    for fixed, real in zip(out, twin, strict=True):
        assert abs(fixed - real) <= bound


@pytest.mark.parametrize("name", ["relative_coupling", "deviation_coupling", PROPOSAL])
def test_a_lagging_rod_is_pushed_on_and_the_others_held_back(name):
    # rod 2 is 0.1 mm behind its reference, the others on theirs
    meas, refs = _inputs([100 * MM] * 4, [0, MM // 10, 0, 0], [0] * 4, [0] * 4, [0] * 4)
    out = [0] * 4
    _design(name).new().update(meas, refs, out)
    assert out[1] > 0
    assert out[0] <= 0 and out[2] <= 0 and out[3] <= 0
    if name != "relative_coupling":  # the ring: only rod 1 (whose neighbour is rod 2) reacts
        assert min(out[0], out[2], out[3]) < 0
    else:
        assert out[0] < 0


def test_master_slave_slaves_wait_for_a_lagging_master():
    meas, refs = _inputs([100 * MM] * 4, [MM // 10, 0, 0, 0], [0] * 4, [0] * 4, [0] * 4)
    out = [0] * 4
    _design("master_slave").new().update(meas, refs, out)
    assert out[0] == 0
    # budget 1: the slaves' coupling is the PD's stiffness on the master's error
    expected = -((PD.kp_permille_per_inc_q24 * (MM // 10) + (1 << 23)) >> 24)
    assert out[1:] == [expected] * 3
    assert expected < 0


def test_mean_deviation_vanishes_when_every_rod_errs_alike():
    meas, refs = _inputs([100 * MM] * 4, [MM] * 4, [0] * 4, [5 * MM] * 4, [0] * 4)
    for name in COUPLINGS:
        if name == "master_slave":
            continue  # a common error is the master's: the slaves follow it
        out = [7] * 4
        _design(name).new().update(meas, refs, out)
        assert out == [0] * 4, name


def test_bias_enters_before_the_saturation():
    meas, refs = _inputs([100 * MM] * 4, [0] * 4, [0] * 4, [0] * 4, [0] * 4)
    pd = ParallelPd(PD)
    torques = [0] * 4
    limit = PD.torque_limit_permille
    pd.update(meas, refs, torques, [0, 10, limit + 1, -limit - 5])
    assert torques == [0, 10, limit, -limit]
    assert pd.saturated == [False, False, True, True]


def test_strategies_are_bit_exact_on_micropython():
    rng = random.Random(10)
    cases = []
    for _ in range(40):
        pos = [rng.randint(0, 170 * MM) for _ in range(4)]
        cases.append(
            (
                pos,
                [rng.randint(-2 * MM, 2 * MM) for _ in range(4)],
                [rng.randint(-50 * MM, 50 * MM) for _ in range(4)],
                [rng.randint(-20 * MM, 20 * MM) for _ in range(4)],
            )
        )
    configs = []
    for name in COUPLINGS:
        c = _design(name)
        if name == "mean_deviation_coupling":
            args = [
                c.c_per_s_q16,
                c.kp_permille_per_inc_q24,
                c.kd_permille_per_inc_s_q24,
                c.rho_permille,
                c.phi_inc_s,
                c.limit_permille,
            ]
            configs.append(("MeanDeviationCouplingConfig", args))
        else:
            cls = type(c).__name__
            configs.append((cls, [c.kp_permille_per_inc_q24, c.kd_permille_per_inc_s_q24, 3000]))
    assert_script_parity(
        """
from firmware import synchronisation as s
from firmware.cycle import RodMeasurements, RodReferences
configs = %r
cases = %r
for cls, args in configs:
    law = getattr(s, cls)(*args).new()
    law.reset(None)
    for pos, dpos, vel, dvel in cases:
        m, r = RodMeasurements(), RodReferences()
        for i in range(4):
            m.position_inc[i] = pos[i]
            m.velocity_inc_s[i] = vel[i]
            r.ref_inc[i] = pos[i] + dpos[i]
            r.vref_inc_s[i] = vel[i] + dvel[i]
        out = [0, 0, 0, 0]
        law.update(m, r, out)
        print(law.name, out)
"""
        % (configs, cases)
    )
