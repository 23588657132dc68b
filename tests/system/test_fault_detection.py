"""Detection end to end on seed 0: faults the current firmware (and the drives' own
watchdogs) already detect, injected at 1 s of rod-exercise on the coupled plant while the
rods move at about 16 mm/s. The bounds are the issue's targets; the measured values (seed 0)
are in docs/faults.md."""

import pytest

import exohil
from protocol import emcy

T_INJECT_S = 1.0

CASES = {
    # spec: (duration s, detected_by starts with, EMCY codes, detect bound ms, safe bound ms)
    "power-loss:2@1s": (
        1.15,
        "controller: rod 2: feedback lost",
        {emcy.SUP_LOST_COMMUNICATION},
        10,
        150,
    ),
    "heartbeat-stop:4@1s": (
        1.3,
        "controller: rod 4: feedback lost",
        {emcy.SUP_LOST_COMMUNICATION},
        250 + 50,  # the consumer time plus 50 ms
        None,
    ),
    "controller-crash@1s": (
        1.06,
        "drive ",
        {emcy.SYNC_ERROR, emcy.RPDO_TIMEOUT},
        8,  # the drives' SYNC / RPDO watchdog: 3 to 5 cycles
        50,  # quick stop ramp, then the bridge off
    ),
    "sync-loss@1s": (1.06, "drive ", {emcy.SYNC_ERROR}, 8, 50),
    "push:2@1s+50ms:600N": (
        1.06,
        "controller: rod 2: rod force beyond its limit",
        {emcy.SUP_ROD_FORCE},
        5,
        None,
    ),
    "encoder-jump:2@1s:5mm": (
        1.06,
        "controller: rod 2: position sensor implausible",
        {emcy.SUP_SENSOR_FAULT},
        5,
        None,
    ),
    # a TPDO1 late by whole cycles echoes an older SYNC counter: stale, not fresh
    "delay:2@1s+500ms:5ms": (
        1.06,
        "controller: rod 2: feedback lost",
        {emcy.SUP_LOST_COMMUNICATION},
        10,
        None,
    ),
    "bus-off:2@1s": (
        1.06,
        "controller: rod 2: feedback lost",
        {emcy.SUP_LOST_COMMUNICATION},
        10,
        None,
    ),
}


@pytest.mark.parametrize("spec", sorted(CASES))
def test_the_fault_is_detected_in_time_and_the_plant_ends_safe(spec):
    duration, by, codes, detect_ms, safe_ms = CASES[spec]
    result = exohil.run("rod-exercise", duration_s=duration, seed=0, faults=[spec]).as_dict()
    (item,) = result["injected"]
    assert item["spec"] == spec and item["t_inject_s"] == T_INJECT_S
    assert item["detected"], item
    assert item["detected_by"].startswith(by), item
    assert item["code"] in codes
    assert 0 < (item["t_detect_s"] - T_INJECT_S) * 1e3 <= detect_ms, item
    if safe_ms is not None:
        assert item["t_safe_s"] is not None, item
        assert item["t_safe_s"] <= T_INJECT_S + safe_ms * 1e-3, item
        # rods moving at 16 mm/s need more than 5 ms to come to rest
        assert item["t_safe_s"] > item["t_detect_s"] + 0.005, item
    assert item["max_overtravel_mm"] == 0.0
    if item["detected_by"].startswith("controller"):  # its telemetry's, None until it has one
        assert item["stop_category"] == result["controller"].get("stop_category")
    else:
        assert item["stop_category"] is None


def test_an_over_force_push_shows_in_the_force_after_injection():
    result = exohil.run(
        "rod-exercise", duration_s=1.03, seed=0, faults=["push:2@1s+20ms:600N"]
    ).as_dict()
    (item,) = result["injected"]
    assert item["max_force_N"] > 600.0
    # the peak came after the injection: the plant's own exact peak, not a 1 ms sample
    assert result["rods"][1]["peak_force_N"] == item["max_force_N"]


def test_a_fault_after_the_end_of_the_run_is_reported_not_injected():
    result = exohil.run("rod-exercise", duration_s=0.1, seed=0, faults=["runaway:1@1s"]).as_dict()
    (item,) = result["injected"]
    assert item["t_inject_s"] is None and not item["detected"]
    assert item["max_force_N"] is None and item["t_safe_s"] is None
