"""Cost of the synchronisation laws (firmware/synchronisation.py) on CPython and MicroPython.

    python bench/bench_synchronisation.py [--n N]

Per control cycle (four rods at once): the PD tracker alone, each strategy's update alone,
and the PD tracker with mean deviation coupling (what the pipeline's tracker phase costs
with it). The gains are the coupled plant's design (hostsim/sync_design.py, which cannot
run on MicroPython); the cost does not depend on their values. Inputs: a mid-stroke posture
with errors of a few tenths of a mm. Speed is measured here, never asserted in tests.
"""

import dual


def run_benchmarks(n):
    from firmware import synchronisation as s
    from firmware.cycle import RodMeasurements, RodReferences
    from firmware.rod_control import RodPdConfig

    pd = RodPdConfig(375060, 15918, 33609, 4389, 106, 16384, 3000)
    configs = (
        ("master_slave", s.MasterSlaveConfig(375060, 15918, 3000)),
        ("relative_coupling", s.RelativeCouplingConfig(187530, 7959, 3000)),
        ("deviation_coupling", s.DeviationCouplingConfig(62510, 2653, 3000)),
        (
            "mean_deviation_coupling",
            s.MeanDeviationCouplingConfig(2017276, 250040, 16246, 64, 50432, 3000),
        ),
    )
    meas, refs = RodMeasurements(), RodReferences()
    for rod in range(4):
        meas.position_inc[rod] = 800000 + 40000 * rod
        meas.velocity_inc_s[rod] = 30000 - 9000 * rod
        refs.ref_inc[rod] = meas.position_inc[rod] + 1200 - 700 * rod
        refs.vref_inc_s[rod] = meas.velocity_inc_s[rod] + 2500 * rod - 4000
        refs.aref_inc_s2[rod] = 100000 - 30000 * rod
    out = [0, 0, 0, 0]

    def loop(law):
        def run(m):
            for _ in range(m):
                law.update(meas, refs, out)

        return run

    benchmarks = [("pd_tracker", loop(pd.new()))]
    for name, config in configs:
        benchmarks.append((name, loop(config.new())))
    wrapped = s.SynchronisedTrackerConfig(pd, configs[-1][1]).new()
    benchmarks.append(("pd+mean_deviation_coupling", loop(wrapped)))
    return dual.measure(benchmarks, n)


if __name__ == "__main__":
    dual.main(__file__, run_benchmarks)
