"""The supervisor against injected sensor and drive faults, in lockstep runs on both plants.

Each test injects one fault into drive 2 during `rod-exercise` (through the drive's sensor
fault hooks or by wrapping its power stage), steps the runner, and checks in the plant's
truth: the stop comes within the detection target (sensor faults 150 ms, runaway 50 ms) and
the rods stay inside the hard stroke. The check that fires first depends on the plant: a
load cell offset, or a runaway rod's force step, moves a load-cell-corrected length at once,
so the posture's residual (force fight) may see it one or two TPDO2 samples before the
plausibility check does; a frozen encoder on the independent plant lets the rod's force
through its limit, or its length out of the others' posture, first. Each case lists the
codes that count as detecting it.
"""

import pytest

from firmware.supervisor import (
    CAT_HOLD,
    CAT_TORQUE_OFF,
    STOP_FORCE_FIGHT,
    STOP_FROZEN_ENCODER,
    STOP_LOAD_CELL_MISMATCH,
    STOP_NONE,
    STOP_ROD_FORCE,
    STOP_STUCK_LOAD_CELL,
    STOP_TORQUE_IMPLAUSIBLE,
)
from hostsim.runner import RunConfig
from hostsim.scenario import rod_exercise
from protocol import units

ROD = 1  # drive 2
INJECT_US = 1_500_000  # rods well into the first (flexion) move
HARD_MIN_M = (units.ROD_MIN_LENGTH_UM + 2000) * 1e-6
HARD_MAX_M = (units.ROD_MAX_LENGTH_UM - 2000) * 1e-6


def _frozen_encoder(drive):
    drive.encoder.fault = lambda value, s: s.last


def _stuck_load_cell(drive):
    drive.load_cell.fault = lambda value, s: s.last


def _load_cell_offset(drive):
    drive.load_cell.fault = lambda value, s: value + 2000  # +200 N


def _torque_sign_flip(drive):
    stage = drive.stage
    healthy = stage.command_torque
    stage.command_torque = lambda torque_Nm: healthy(-torque_Nm)


# case -> (injection, the check made for it, other checks that may see it first, target)
CASES = {
    # independent plant: the frozen rod's length leaves the others' posture (force fight) or
    # its force its limit, whichever shows first (the SYNC counter byte moved it by 8 us)
    "frozen-encoder": (
        _frozen_encoder,
        STOP_FROZEN_ENCODER,
        {STOP_ROD_FORCE, STOP_FORCE_FIGHT},
        150_000,
    ),
    "stuck-load-cell": (_stuck_load_cell, STOP_STUCK_LOAD_CELL, set(), 150_000),
    "load-cell-offset": (_load_cell_offset, STOP_LOAD_CELL_MISMATCH, {STOP_FORCE_FIGHT}, 150_000),
    "runaway": (_torque_sign_flip, STOP_TORQUE_IMPLAUSIBLE, {STOP_FORCE_FIGHT}, 50_000),
}


def _inject_and_watch(running_runner, plant, inject, watch_us=400_000):
    runner = running_runner(rod_exercise(), RunConfig(duration_s=5.0, plant=plant))
    runner.run_until(INJECT_US)
    ctrl = runner.controller
    assert ctrl.supervisor.stop_code == STOP_NONE
    inject(runner.drives[ROD])
    t0 = runner.now_us
    t_stop = None
    lo = hi = None
    while runner.now_us < t0 + watch_us:
        runner.run_until(runner.now_us + 1000)
        for rod in range(4):
            length = runner.plant.rod_length_m(rod)
            lo = length if lo is None or length < lo else lo
            hi = length if hi is None or length > hi else hi
        if t_stop is None and ctrl.supervisor.stop_code != STOP_NONE:
            t_stop = runner.now_us
    return runner, t0, t_stop, lo, hi


@pytest.mark.parametrize("plant", ["coupled", "independent"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_an_injected_fault_is_detected_in_time_and_the_rods_stay_in_stroke(
    running_runner, plant, case
):
    inject, code, also, target_us = CASES[case]
    runner, t0, t_stop, lo, hi = _inject_and_watch(running_runner, plant, inject)
    ctrl = runner.controller
    assert t_stop is not None, "not detected"
    sup = ctrl.supervisor
    assert sup.stop_code == code or sup.stop_code in also, ctrl.stop_reason
    assert sup.stop_rod == (-1 if sup.stop_code == STOP_FORCE_FIGHT else ROD)
    assert t_stop - t0 <= target_us
    assert lo >= HARD_MIN_M and hi <= HARD_MAX_M
    telemetry = ctrl.telemetry()
    assert telemetry["phase"] == "STOPPED"
    if sup.stop_code in (STOP_FROZEN_ENCODER, STOP_TORQUE_IMPLAUSIBLE):
        # the faulty drive's torque off at once, the others brake and hold the trunk
        assert telemetry["stop_category"] == CAT_TORQUE_OFF
        assert telemetry["stop_categories"] == [CAT_HOLD, CAT_TORQUE_OFF, CAT_HOLD, CAT_HOLD]


def test_after_a_runaway_the_other_drives_hold_enabled_and_the_faulty_one_is_off(running_runner):
    """Category 2 relies on the emulated drive's halt (controlword bit 8): it stays
    OPERATION ENABLED, brakes along 0x6085 and holds the rod at rest."""
    runner, _t0, t_stop, _lo, _hi = _inject_and_watch(
        running_runner, "coupled", _torque_sign_flip, watch_us=800_000
    )
    assert t_stop is not None
    states = [d.telemetry()["cia402_state"] for d in runner.drives]
    assert states[ROD] == "SWITCH ON DISABLED"
    assert [s for r, s in enumerate(states) if r != ROD] == ["OPERATION ENABLED"] * 3
    for rod in range(4):
        if rod != ROD:
            assert runner.drives[rod].telemetry()["power_stage"] == "brake"
            speed_m_s = abs(runner.plant.motor_speed_rad_s(rod)) * 0.002 / 6.283185307
            assert speed_m_s < 0.001  # held: under 1 mm/s


@pytest.mark.parametrize("plant", ["coupled", "independent"])
def test_a_drifting_load_cell_is_caught_against_the_motor_torque(running_runner, plant):
    """An offset that grows by 2 N a reading (a drifting bridge) moves the corrected length
    too slowly for the residual; the load cell vs torque check stops it within 150 ms of
    the offset passing its tolerance."""
    reads = []

    def drift(drive):
        def fault(value, s):
            reads.append(1)
            return value + 20 * len(reads)

        drive.load_cell.fault = fault

    runner, t0, t_stop, lo, hi = _inject_and_watch(running_runner, plant, drift, 600_000)
    sup = runner.controller.supervisor
    assert sup.stop_code == STOP_LOAD_CELL_MISMATCH and sup.stop_rod == ROD
    tolerance_reads = sup.config.load_cell_tolerance_dN // 20  # one reading a cycle
    t_cross = t0 + tolerance_reads * RunConfig().cycle_us
    assert 0 < t_stop - t_cross <= 150_000
    assert lo >= HARD_MIN_M and hi <= HARD_MAX_M


def test_an_operator_reset_is_refused_while_the_load_cell_stays_stuck(running_runner):
    runner, _t0, t_stop, _lo, _hi = _inject_and_watch(
        running_runner, "coupled", _stuck_load_cell, 200_000
    )
    ctrl = runner.controller
    assert ctrl.supervisor.stop_code == STOP_STUCK_LOAD_CELL
    ctrl.request_reset()
    runner.run_until(runner.now_us + 20_000)
    telemetry = ctrl.telemetry()
    assert telemetry["phase"] == "STOPPED" and telemetry["refused_resets"] == 1
    assert telemetry["resets"] == 0 and "reset refused" in telemetry["stop_reason"]
    runner.drives[ROD].load_cell.fault = None  # the cell works again
    runner.run_until(runner.now_us + 20_000)
    ctrl.request_reset()
    runner.run_until(runner.now_us + 100_000)
    telemetry = ctrl.telemetry()
    assert telemetry["resets"] == 1 and telemetry["refused_resets"] == 1
    assert telemetry["phase"] == "RUN" and telemetry["stop_category"] is None
