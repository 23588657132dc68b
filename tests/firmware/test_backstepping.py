"""The backstepping tracker (firmware/backstepping.py) against its float twin and its bounds.

Oracle bounds, on inputs recorded from a closed-loop lockstep run (lumbar, coupled plant,
LuGre with drift; 2.5 s from the NMT start), fixed point vs hostsim/twins/backstepping.py
fed the same inputs: torque within 1.5 pm (the output's own rounding is 0.5 pm; measured
1.03 pm over 8 s), mu^ and v^ within 1e-3, D^ within 0.05 pm, z^ within 0.05 inc.
"""

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.backstepping import BacksteppingConfig
from firmware.cycle import RodMeasurements, RodReferences
from firmware.int32 import INT32_MAX, INT32_MIN
from hostsim.plant.params import RodParams
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import lumbar
from hostsim.tuning_backstepping import design_for_plant, design_gains, to_config
from hostsim.twins.backstepping import BacksteppingTwin

GAINS = design_gains()
CONFIG = to_config(GAINS)
# bounds so narrow that nearly every update meets them: the projection itself is exercised
TIGHT = dataclasses.replace(
    GAINS,
    mu_bounds=(0.999, 1.001),
    v_bounds=(0.999, 1.001),
    d_max=0.01,
    z_max=0.001,
    phi_max=1e-5,
)


@pytest.fixture(scope="module")
def recorded():
    """Per RUN cycle: the tracker's inputs and the torques the controller sent."""
    runner = LockstepRunner(lumbar(), RunConfig(duration_s=2.5, seed=3, tracker="backstepping"))
    rows = []

    def probe(node):
        if node.phase != 2:
            return
        m, r = node.meas, node.refs
        rows.append(
            (
                list(m.position_inc),
                list(m.velocity_inc_s),
                list(m.force_dN),
                list(m.fresh),
                list(r.ref_inc),
                list(r.vref_inc_s),
                list(r.aref_inc_s2),
                list(node.torque_permille),
            )
        )

    runner.controller.observer = probe
    runner.run()
    assert len(rows) > 1000
    return rows


def _load(meas, refs, row):
    p, v, f, fresh, x, vr, ar, _ = row
    meas.position_inc[:] = p
    meas.velocity_inc_s[:] = v
    meas.force_dN[:] = f
    meas.fresh[:] = fresh
    refs.ref_inc[:] = x
    refs.vref_inc_s[:] = vr
    refs.aref_inc_s2[:] = ar


def test_fixed_point_follows_its_float_twin_on_recorded_inputs(recorded):
    fw = CONFIG.new()
    twin = BacksteppingTwin(GAINS)
    meas, refs = RodMeasurements(), RodReferences()
    fw.reset(meas)
    twin.reset()
    worst = {"torque": 0.0, "mu": 0.0, "v": 0.0, "d": 0.0, "z": 0.0}
    torques = [0] * 4
    moved = 0
    for row in recorded:
        _load(meas, refs, row)
        fw.update(meas, refs, torques)
        assert torques == row[7]  # the recording is what the controller computed
        for rod in range(4):
            u = twin.rod_update(rod, *(row[k][rod] for k in range(7)))
            s = twin.rods[rod]
            worst["torque"] = max(worst["torque"], abs(torques[rod] - u))
            worst["mu"] = max(worst["mu"], abs(fw.mu_q24[rod] / 2**24 - s.mu))
            worst["v"] = max(worst["v"], abs(fw.v_q24[rod] / 2**24 - s.v))
            worst["d"] = max(worst["d"], abs(fw.d_permille_q16[rod] / 2**16 - s.d))
            worst["z"] = max(worst["z"], abs(fw.z_inc_q16[rod] / 2**16 - s.z))
            moved = max(moved, abs(row[1][rod]))
    assert moved > 10000  # the rods moved: the friction terms and the laws ran
    assert worst["torque"] <= 1.5, worst
    assert worst["mu"] <= 1e-3 and worst["v"] <= 1e-3, worst
    assert worst["d"] <= 0.05 and worst["z"] <= 0.05, worst


def test_the_design_places_a_triple_pole():
    g = design_gains()
    j = g.j
    coeffs = (g.h1 + g.h4 / j, g.h2 + g.k_e / j + g.h1 * g.h4 / j, g.h2 * g.h4 / j)
    lam = g.h1
    assert coeffs == pytest.approx((3 * lam, 3 * lam**2, lam**3), rel=1e-12)


def test_the_independent_plant_design_has_no_load_feedforward_and_the_full_inertia():
    coupled = design_gains(design=design_for_plant("coupled"))
    independent = design_gains(design=design_for_plant("independent"))
    params = RodParams()
    ratio = params.reflected_inertia_kg_m2 / params.motor.rotor_inertia_kg_m2
    assert coupled.tb > 0 and independent.tb == 0 and independent.tb_loss == 0
    assert independent.j == pytest.approx(coupled.j * ratio)


def test_config_round_trips_through_its_argument_list():
    again = BacksteppingConfig(*CONFIG.args())
    assert again.args() == CONFIG.args()
    with pytest.raises(ValueError):
        BacksteppingConfig(*CONFIG.args()[:-1])


def _one_rod(config, e_inc, w_inc_s=0, fresh=True, force_dN=0):
    meas, refs = RodMeasurements(), RodReferences()
    tracker = config.new()
    tracker.reset(meas)
    for rod in range(4):
        meas.position_inc[rod] = 100000
        meas.velocity_inc_s[rod] = w_inc_s
        meas.force_dN[rod] = force_dN
        meas.fresh[rod] = fresh
        refs.ref_inc[rod] = 100000 + e_inc
    return tracker, meas, refs


def test_saturation_freezes_the_integral_and_the_estimates():
    tracker, meas, refs = _one_rod(CONFIG, e_inc=10_000_000, w_inc_s=20000)
    torques = [0] * 4
    for _ in range(50):
        tracker.update(meas, refs, torques)
    assert tracker.saturated == [True] * 4
    assert torques == [CONFIG.torque_limit_permille] * 4
    assert tracker.phi_inc_us == [0] * 4
    assert tracker.d_permille_q16 == [0] * 4
    assert tracker.mu_q24 == [1 << 24] * 4
    # unsaturated, the same error integrates
    tracker, meas, refs = _one_rod(CONFIG, e_inc=1000, w_inc_s=20000)
    tracker.update(meas, refs, torques)
    assert tracker.saturated == [False] * 4
    assert tracker.phi_inc_us == [1000 * CONFIG.dt_us] * 4
    assert tracker.d_permille_q16[0] > 0


def test_a_stale_rod_learns_nothing_but_still_gets_a_torque():
    tracker, meas, refs = _one_rod(CONFIG, e_inc=1000, w_inc_s=20000, fresh=False)
    torques = [0] * 4
    tracker.update(meas, refs, torques)
    assert torques[0] > 0
    assert tracker.phi_inc_us == [0] * 4
    assert tracker.z_inc_q16 == [0] * 4
    assert tracker.d_permille_q16 == [0] * 4


def test_bias_is_added_before_saturation():
    tracker, meas, refs = _one_rod(CONFIG, e_inc=500, w_inc_s=3000, force_dN=200)
    plain = [0] * 4
    tracker.update(meas, refs, plain)
    limit = CONFIG.torque_limit_permille
    for bias in ([7, -7, 0, 123], [limit, 0, 0, -2 * limit]):
        tracker, meas, refs = _one_rod(CONFIG, e_inc=500, w_inc_s=3000, force_dN=200)
        out = [0] * 4
        tracker.update(meas, refs, out, bias_permille=bias)
        want = [max(-limit, min(limit, p + b)) for p, b in zip(plain, bias, strict=True)]
        assert out == want
        assert tracker.saturated == [abs(p + b) > limit for p, b in zip(plain, bias, strict=True)]


def test_the_load_cell_force_is_fed_forward_through_the_screw():
    # T_b = p F / eta when driving (v* > band, F > 0): 1000 dN on the 2 mm screw
    tracker, meas, refs = _one_rod(CONFIG, e_inc=0, force_dN=1000)
    band = CONFIG.tb_band_inc_s
    for rod in range(4):
        refs.vref_inc_s[rod] = 2 * band
        meas.velocity_inc_s[rod] = 2 * band
    with_force = [0] * 4
    tracker.update(meas, refs, with_force)
    tracker, meas, refs = _one_rod(CONFIG, e_inc=0, force_dN=0)
    for rod in range(4):
        refs.vref_inc_s[rod] = 2 * band
        meas.velocity_inc_s[rod] = 2 * band
    without = [0] * 4
    tracker.update(meas, refs, without)
    p_F_Nm = 100.0 * 2e-3 / (2 * math.pi)
    expected_pm = p_F_Nm / 0.9 / 94e-6
    assert with_force[0] - without[0] == pytest.approx(expected_pm, abs=1.0)


INT = st.integers(INT32_MIN, INT32_MAX)
SMALL = st.integers(-200_000, 200_000)
CYCLE = st.tuples(
    st.one_of(INT, SMALL),  # position
    st.one_of(INT, SMALL),  # velocity
    st.integers(-32768, 32767),  # force
    st.booleans(),  # fresh
    st.one_of(INT, SMALL),  # reference
    st.one_of(INT, SMALL),  # reference velocity
    st.one_of(INT, SMALL),  # reference acceleration
    st.integers(-40000, 40000),  # bias
)


@settings(max_examples=80, deadline=None)
@given(st.sampled_from([GAINS, TIGHT]), st.lists(CYCLE, min_size=1, max_size=25))
def test_estimates_stay_within_their_bounds_for_any_input(g, cycles):
    c = to_config(g)
    fw = c.new()
    twin = BacksteppingTwin(g)
    meas, refs = RodMeasurements(), RodReferences()
    fw.reset(meas)
    twin.reset()
    torques = [0] * 4
    limit = c.torque_limit_permille
    for x, w, f, fresh, ref, vref, aref, bias in cycles:
        for rod in range(4):
            meas.position_inc[rod] = x
            meas.velocity_inc_s[rod] = w
            meas.force_dN[rod] = f
            meas.fresh[rod] = fresh
            refs.ref_inc[rod] = ref
            refs.vref_inc_s[rod] = vref
            refs.aref_inc_s2[rod] = aref
        fw.update(meas, refs, torques, bias_permille=[bias] * 4)
        twin_u = twin.rod_update(0, x, w, f, fresh, ref, vref, aref, bias)
        assert -limit <= twin_u <= limit
        for rod in range(4):
            assert -limit <= torques[rod] <= limit
            assert c.mu_min_q24 <= fw.mu_q24[rod] <= c.mu_max_q24
            assert c.v_min_q24 <= fw.v_q24[rod] <= c.v_max_q24
            assert abs(fw.d_permille_q16[rod]) <= c.d_max_permille_q16
            assert abs(fw.z_inc_q16[rod]) <= c.z_max_inc_q16
            assert abs(fw.phi_inc_us[rod]) <= c.phi_max_inc_us
            assert INT32_MIN <= fw.e2_inc_s[rod] <= INT32_MAX
        s = twin.rods[0]
        assert g.mu_bounds[0] <= s.mu <= g.mu_bounds[1]
        assert g.v_bounds[0] <= s.v <= g.v_bounds[1]
        assert abs(s.d) <= g.d_max and abs(s.z) <= g.z_max and abs(s.phi) <= g.phi_max
