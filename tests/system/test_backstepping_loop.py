"""The backstepping tracker in the closed loop: thresholds, its float twin, determinism, CLI.

Default scenario (lumbar, coupled plant, LuGre friction with drifting mu and v), 7 s from
the start (the 5 s ramp and the first two seconds of the exercise): every rod within
0.3 mm (max) and 0.1 mm (RMS) of its reference (the issue's targets; the PD measures about
1.0 mm max here), the run in RUN with no supervisor stop, no torque saturation (the
peak stays below half the limit). The fixed-point controller's RMS error, over all four
rods, within 10 % of the same loop run with the float twin as the tracker.
"""

import json

import numpy as np
import pytest

import hostsim.system as system
from hostsim.cli import main as cli
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import lumbar, rod_exercise
from hostsim.tuning_backstepping import design_gains
from hostsim.twins.backstepping import TwinTrackerConfig
from protocol import units

DURATION_S = 7.0


def _run(duration_s=DURATION_S, seed=0):
    return LockstepRunner(
        lumbar(), RunConfig(duration_s=duration_s, seed=seed, tracker="backstepping")
    ).run()


@pytest.fixture(scope="module")
def fixed_run():
    return _run().as_dict()


def _rms_all_rods(result):
    return float(np.sqrt(np.mean([r["rms_error_mm"] ** 2 for r in result["rods"]])))


def test_backstepping_tracks_within_the_targets(fixed_run):
    r = fixed_run
    assert r["controller"]["tracker"] == "backstepping"
    assert r["controller_phase"] == "RUN" and r["controller"]["stop_code"] == 0
    limit_mNm = design_gains().torque_limit_permille * units.RATED_TORQUE_MNM / 1000
    for rod in r["rods"]:
        assert rod["max_error_mm"] <= 0.3, rod
        assert rod["rms_error_mm"] <= 0.1, rod
        assert rod["peak_torque_mNm"] < limit_mNm / 2, rod


def test_fixed_point_rms_is_within_ten_percent_of_the_float_twin(fixed_run, monkeypatch):
    monkeypatch.setattr(
        system,
        "tracker_config_for",
        lambda c: TwinTrackerConfig(design_gains(c.rod_params, cycle_us=c.cycle_us)),
    )
    float_run = _run().as_dict()
    assert float_run["controller"]["tracker"] == "backstepping-float"
    fixed, twin = _rms_all_rods(fixed_run), _rms_all_rods(float_run)
    assert abs(fixed - twin) <= 0.1 * twin, (fixed, twin)


def test_same_seed_same_run():
    wall = {"wall_time_s", "realtime_factor", "cost_us_per_cycle"}
    a, b = (
        {k: v for k, v in _run(1.5, seed=4).as_dict().items() if k not in wall} for _ in range(2)
    )
    assert a == b
    c = {k: v for k, v in _run(1.5, seed=5).as_dict().items() if k not in wall}
    assert a["rods"] != c["rods"]


def test_cli_runs_the_backstepping_tracker(capsys):
    argv = ["run", "--tracker", "backstepping", "--duration", "0.5", "--json", "--no-progress"]
    assert cli.main(argv) == 0
    assert json.loads(capsys.readouterr().out)["controller"]["tracker"] == "backstepping"


def test_independent_plant_runs_without_load_cell_feedforward():
    # its load cell reads the rigid load's inertia: fed forward a cycle late that is unstable
    # (hostsim/tuning_backstepping.py design_for_plant), so that plant's design leaves it out
    config = RunConfig(duration_s=2.0, plant="independent", tracker="backstepping")
    result = LockstepRunner(rod_exercise(), config).run().as_dict()
    assert result["controller_phase"] == "RUN"
    assert all(rod["max_error_mm"] <= 0.03 for rod in result["rods"]), result["rods"]
