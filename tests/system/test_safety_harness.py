"""The safety harness (exohil.testing): cases replay frame for frame, a fault injected while
running is the same as one scheduled from the start, failing cases are saved with their
trace, and the invariants fire on what they guard."""

import dataclasses
import json

import can
import numpy as np
import pytest

import exohil.testing as xt

pytestmark = pytest.mark.timeout(600)


def _frames(outcome):
    return [(t, f.can_id, bytes(f.data)) for t, f in outcome.frames]


def test_a_fault_injected_while_running_is_the_run_with_it_scheduled():
    session = xt.Session(xt.SafetyCase("rod-exercise", duration_s=1.5))
    session.advance_to(0.8)
    assert session.inject("encoder-freeze:2+300ms") == "encoder-freeze:2@800ms+300ms"
    session.advance_to(1.5)
    live = session.outcome()
    assert live.case.faults == ("encoder-freeze:2@800ms+300ms",)
    again = xt.run_case(live.case)
    assert _frames(again) == _frames(live)
    assert again.injected() == live.injected()
    assert np.array_equal(again.length_mm, live.length_mm)


def test_a_saved_case_replays_with_its_trace_and_truth(tmp_path):
    case = xt.SafetyCase(
        xt.RodMovesSpec((((0.3, 290.0),), ((0.3, 250.0),), ((0.3, 260.0),), ((0.3, 280.0),))),
        duration_s=1.0,
        faults=("loadcell-offset:3@600ms:200N",),
        resets=(0.9,),
        muscle_share=0.6,
    )
    outcome = xt.run_case(case)
    paths = outcome.save(str(tmp_path / "case"))
    with open(paths["case"]) as f:
        saved = json.load(f)
    assert xt.SafetyCase.from_dict(saved["case"]) == case
    assert saved["summary"]["injected"][0]["spec"] == "loadcell-offset:3@600ms:200N"
    trace = list(can.LogReader(paths["trace"]))
    assert len(trace) == len(outcome.frames) and len(trace) > 100
    with open(paths["truth"]) as f:
        rows = f.read().splitlines()
    assert len(rows) == len(outcome.t_s) + 1
    again = xt.replay(str(tmp_path / "case"))
    assert _frames(again) == _frames(outcome)


def test_check_saves_the_failing_case_and_names_the_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("EXOHIL_FAILURES", str(tmp_path))
    outcome = xt.run_case(xt.SafetyCase("nominal", duration_s=0.5))

    def never(outcome):
        raise xt.SafetyViolation("planted")

    with pytest.raises(xt.SafetyViolation, match="planted .*saved in .*my-test"):
        xt.check(outcome, never, name="my-test")
    assert sorted(p.name for p in (tmp_path / "my-test").iterdir()) == [
        "case.json",
        "trace.log",
        "truth.csv",
    ]
    xt.check(outcome, xt.rods_within_stroke, xt.no_motion_after_stop)  # a healthy run passes


def test_the_invariants_fire_on_what_they_guard():
    outcome = xt.run_case(
        xt.SafetyCase("rod-exercise", duration_s=1.3, faults=("encoder-jump:2@1s:5mm",))
    )
    xt.check_all(outcome)
    broken = dataclasses.replace(outcome, length_mm=outcome.length_mm.copy())
    broken.length_mm[-1, 2] = xt.rods_within_stroke.__globals__["HARD_MAX_MM"] + 6
    with pytest.raises(xt.SafetyViolation, match="rod 3"):
        xt.rods_within_stroke(broken)
    broken = dataclasses.replace(outcome, force_N=outcome.force_N.copy())
    broken.force_N[-1, 0] = 900.0
    with pytest.raises(xt.SafetyViolation, match="rod 1 force 900"):
        xt.rod_forces_within(broken)
    # after the stop, a held rod that creeps, or a stage that drives torque again
    assert outcome.phase[-1] == "STOPPED"
    broken = dataclasses.replace(outcome, length_mm=outcome.length_mm.copy())
    broken.length_mm[-1, 0] += 3.0
    with pytest.raises(xt.SafetyViolation, match="held rod 1 moved 3.0 mm"):
        xt.no_motion_after_stop(broken)
    broken = dataclasses.replace(outcome, stage=outcome.stage.copy())
    broken.stage[-1, 3] = xt.STAGE_TORQUE
    with pytest.raises(xt.SafetyViolation, match="rod 4 driven with torque"):
        xt.no_motion_after_stop(broken)
    record = dict(outcome.injected()[0])
    late = dataclasses.replace(outcome, result=dict(outcome.result))
    late.result["injected"] = [dict(record, t_detect_s=record["t_inject_s"] + 0.2)]
    with pytest.raises(xt.SafetyViolation, match="detected after 200.0 ms"):
        xt.faults_detected(late)
    moving = dataclasses.replace(outcome, speed_mm_s=outcome.speed_mm_s.copy())
    moving.speed_mm_s[-5:, 1] = 5.0
    xt.safe_after_faults(outcome, {"encoder-jump": 0.2})
    with pytest.raises(xt.SafetyViolation, match="still not safe at 1.300 s"):
        xt.safe_after_faults(moving, {"encoder-jump": 0.2})


# rod 1 asked 23 mm out in 1 s, against a hard stroke narrowed to 281.5 mm (10 mm out)
NARROW_LIMIT_MM = 281.5
NARROW_CASE = xt.SafetyCase(
    scenario=xt.RodMovesSpec((((1.0, 295.0),),) + (((1.0, 271.57),),) * 3),
    duration_s=1.6,
    seed=1,
    supervisor={"hard_max_inc": (int(NARROW_LIMIT_MM * 1000) - 165_000) * 1024 // 125},
)


def test_a_case_narrows_the_supervisors_stroke_and_its_walls_hold_the_rod_inside():
    """The case's supervisor limits reach the controller: the soft walls shape the command
    over the last 10 mm (nothing latches) and the rod stops short of the narrowed limit;
    without the override the same move runs 10 mm further."""
    outcome = xt.run_case(NARROW_CASE)
    assert (outcome.stop_code == 0).all() and outcome.result["faults"] == []
    assert NARROW_LIMIT_MM - 3.0 < outcome.length_mm[:, 0].max() <= NARROW_LIMIT_MM
    wide = xt.run_case(dataclasses.replace(NARROW_CASE, supervisor=()))
    assert wide.length_mm[:, 0].max() > NARROW_LIMIT_MM + 5.0
    again = xt.SafetyCase.from_dict(json.loads(json.dumps(NARROW_CASE.as_dict())))
    assert again == NARROW_CASE and again.command_line() is None  # the CLI has no such option
    with pytest.raises(ValueError, match="no limit"):
        xt.Session(dataclasses.replace(NARROW_CASE, supervisor={"hard_max_mm": 1}))


@pytest.mark.parametrize("plant", ["coupled", "independent"])
def test_an_encoder_frozen_at_rest_is_found_once_the_rod_moves_before_it_moves_far(plant):
    """A frozen encoder on a resting rod reads as a resting rod: nothing to see until the
    rod really moves (docs/safety.md). Frozen at 0.6 s, rod 2 asked to move at 1.2 s (a
    0.5 s minimum-jerk move of 5 mm, which the controller only gets going once its torque
    passes the screw's static friction): found within 40 ms of the rod's true motion (2
    TPDO2 periods), after at most 0.5 mm of travel."""
    moves = (((1.2, 271.57),), ((1.2, 271.57), (0.5, 276.57))) + (((1.2, 271.57),),) * 2
    case = xt.SafetyCase(
        xt.RodMovesSpec(moves), 1.5, seed=1, plant=plant, faults=("encoder-freeze:2@600ms",)
    )
    outcome = xt.run_case(case)
    (record,) = outcome.injected()
    assert record["detected"] and "encoder frozen" in record["detected_by"]
    t_detect = record["t_detect_s"]
    moving = np.flatnonzero((outcome.t_s > 1.2) & (np.abs(outcome.speed_mm_s[:, 1]) > 0.5))
    t_moving = outcome.t_s[moving[0]]
    assert 1.2 < t_moving < t_detect <= t_moving + 0.040
    i0, i1 = np.searchsorted(outcome.t_s, (1.2, t_detect))
    assert abs(outcome.length_mm[i1, 1] - outcome.length_mm[i0, 1]) <= 0.5
