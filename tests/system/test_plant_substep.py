"""Runs integrate the plant at 200 us sub-steps (RunConfig.plant_substep_us): inside the
friction model's stability limit, and a run gives what it gives at 100 us within stated
bounds (hostsim/plant/coupled.py's docstring; docs/bench.md)."""

import pytest

from hostsim.plant.friction import LuGreParams, max_stable_substep
from hostsim.plant.params import RodParams
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import lumbar, rod_exercise


def test_run_substep_is_inside_the_presliding_limit_over_the_drift_range():
    j = RodParams().motor.rotor_inertia_kg_m2
    h = RunConfig().plant_substep_us * 1e-6
    worst = min(
        max_stable_substep(LuGreParams(), j, mu, v) for mu in (0.8, 1.2) for v in (0.7, 1.3)
    )
    assert h < 0.6 * worst


def _result(scenario, plant, substep_us):
    cfg = RunConfig(duration_s=3.0, plant=plant, plant_substep_us=substep_us)
    return LockstepRunner(scenario, cfg).run().as_dict()


# bounds: tracking error (mm, rms and max), rod extremes (mm), peak force (relative: the
# peak is a transient of the first moves, the most sensitive figure; on the independent
# plant's rigid loads 2.0 % measured since SYNC carries its counter, under 1 % before)
BOUNDS = {"coupled": (0.01, 0.06, 0.15, 0.01), "independent": (0.001, 0.005, 0.005, 0.03)}


@pytest.mark.parametrize("plant, scenario", [("coupled", lumbar), ("independent", rod_exercise)])
def test_200_us_substeps_give_the_100_us_run_within_bounds(plant, scenario):
    fine = _result(scenario(), plant, 100)
    coarse = _result(scenario(), plant, 200)
    assert coarse["controller_phase"] == fine["controller_phase"] == "RUN"
    assert coarse["cycles"] == fine["cycles"]
    assert coarse["faults"] == fine["faults"] == []
    rms, peak, extreme, force = BOUNDS[plant]
    for a, b in zip(fine["rods"], coarse["rods"], strict=True):
        assert abs(a["rms_error_mm"] - b["rms_error_mm"]) < rms
        assert abs(a["max_error_mm"] - b["max_error_mm"]) < peak
        assert abs(a["min_length_mm"] - b["min_length_mm"]) < extreme
        assert abs(a["max_length_mm"] - b["max_length_mm"]) < extreme
        assert abs(a["peak_force_N"] - b["peak_force_N"]) < force * a["peak_force_N"]
