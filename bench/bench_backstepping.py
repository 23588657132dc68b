"""Cost of the backstepping tracker's update against the PD's, on CPython and MicroPython.

    python bench/bench_backstepping.py [--n N]

Runs the loops here, then reruns this file under the `micropython` binary
($EXOHIL_MICROPYTHON or PATH) and prints us per call on both (bench/dual.py). Items, on
four rods moving at 20 000 inc/s (2.4 mm/s) with small errors and a rod force:
- pd_update: firmware.rod_control.ParallelPd.update (four rods);
- backstepping_update: firmware.backstepping.Backstepping.update (four rods, every law);
- friction_terms: the LuGre terms of one rod (g(w) with exp_neg_q30, a dt, S, sigma1' w);
- exp_neg_q30: one fixed-point exp.
The whole controller step is bench/bench_controller_step.py.
Speed is measured here, never asserted in tests.
"""

import dual

# the default designs (hostsim/tuning.py and hostsim/tuning_backstepping.py, coupled plant,
# 2 ms cycle) as argument lists, since MicroPython has no hostsim; the CPython side checks
# that they are still the current designs
PD_ARGS = [375060, 15918, 33609, 4389, 106, 16384, 3000]
BS_ARGS = [2000, 60802, 3932160, 117964800, 109444494, 7296300, 6971915, 10457872, 13038]
BS_ARGS += [167106, 210267999, 350447, 43837, 29185, 21632577, 1081628845, 1454394203]
BS_ARGS += [161599356, 16384, 256337, 10066330, 23488102, 8388608, 25165824, 19660800]
BS_ARGS += [98108346, 3000]


def run_benchmarks(n):
    from firmware import fxmath
    from firmware.backstepping import BacksteppingConfig, friction_terms
    from firmware.cycle import RodMeasurements, RodReferences
    from firmware.rod_control import RodPdConfig

    pd = RodPdConfig(*PD_ARGS).new()
    bs_config = BacksteppingConfig(*BS_ARGS)
    bs = bs_config.new()
    meas, refs = RodMeasurements(), RodReferences()
    for rod in range(4):
        meas.position_inc[rod] = 800000 + 37 * rod
        meas.velocity_inc_s[rod] = 20000 + 500 * rod
        meas.force_dN[rod] = 150 - 90 * rod
        meas.fresh[rod] = True
        refs.ref_inc[rod] = 800000 + 11 * rod
        refs.vref_inc_s[rod] = 20100
        refs.aref_inc_s2[rod] = 3000
    bs.reset(meas)
    pd.reset(meas)
    torques = [0] * 4

    def b_pd(m):
        for _ in range(m):
            pd.update(meas, refs, torques)

    def b_bs(m):
        for _ in range(m):
            bs.update(meas, refs, torques)

    out = [0, 0, 0]

    def b_friction(m):
        for _ in range(m):
            friction_terms(bs_config, 20000, out)

    def b_exp(m):
        for _ in range(m):
            fxmath.exp_neg_q30(-3000000)

    return dual.measure(
        (
            ("pd_update", b_pd),
            ("backstepping_update", b_bs),
            ("friction_terms", b_friction),
            ("exp_neg_q30", b_exp),
        ),
        n,
    )


if __name__ == "__main__":
    import sys

    if not (len(sys.argv) > 1 and sys.argv[1] == "--child"):
        from pathlib import Path

        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from hostsim.tuning import design_for_plant, design_pd
        from hostsim.tuning_backstepping import design_backstepping

        c = design_pd(None, design_for_plant("coupled"))
        current_pd = [
            c.kp_permille_per_inc_q24,
            c.kd_permille_per_inc_s_q24,
            c.kv_permille_per_inc_s_q24,
            c.ka_permille_per_inc_s2_q24,
            c.coulomb_permille,
            c.coulomb_band_inc_s,
            c.torque_limit_permille,
        ]
        if current_pd != PD_ARGS or design_backstepping().args() != BS_ARGS:
            sys.exit("bench_backstepping.py: update PD_ARGS / BS_ARGS to the current designs")
    dual.main(__file__, run_benchmarks)
