"""The supervisor's checks and limits, one hazard at a time, on the measurements it sees.

Each check latches the first stop with its rod; detection happens in the cycle whose
measurements show the hazard (or after the configured number of stale cycles). Limits
shape commands without latching anything.
"""

import pytest

from firmware.cycle import RodMeasurements
from firmware.kinematics import ik_um
from firmware.supervisor import (
    CAT_CONTROLLED_OFF,
    CAT_HOLD,
    CAT_TORQUE_OFF,
    PAPER_ROM_LIMITS_DEG,
    STOP_CATEGORY,
    STOP_DRIVE_NOT_ENABLED,
    STOP_EMCY,
    STOP_FORCE_FIGHT,
    STOP_FROZEN_ENCODER,
    STOP_LOAD_CELL_MISMATCH,
    STOP_LOST_FEEDBACK,
    STOP_NONE,
    STOP_OVER_STROKE,
    STOP_OVERRUN,
    STOP_RANGE_OF_MOTION,
    STOP_ROD_FORCE,
    STOP_ROD_SPEED,
    STOP_SENSOR_JUMP,
    STOP_STUCK_LOAD_CELL,
    STOP_TEXT,
    STOP_TORQUE_IMPLAUSIBLE,
    Supervisor,
    SupervisorConfig,
    deg_to_urad,
    um_to_inc,
)
from protocol import cia402, emcy, emcy_names, units

MID_INC = units.rod_length_um_to_inc(250_000)
NEUTRAL_INC = units.rod_length_um_to_inc(ik_um(0, 0, 0)[0])  # 271.57 mm


def healthy(posture_urad=None):
    """One cycle's measurements of four enabled, fresh rods at a posture (neutral), unloaded."""
    meas = RodMeasurements()
    meas.sample_us = 1_000_000
    meas.state = [cia402.OPERATION_ENABLED] * 4
    meas.fresh = [True] * 4
    meas.heartbeat_age_us = [10_000] * 4
    if posture_urad is None:
        meas.position_inc = [NEUTRAL_INC] * 4
    else:
        meas.position_inc = [units.rod_length_um_to_inc(x) for x in ik_um(*posture_urad)]
    return meas


def test_healthy_measurements_pass_every_check():
    sup = Supervisor(SupervisorConfig(3000))
    assert sup.check(healthy()) == STOP_NONE and sup.latches == 0


def test_defaults_are_the_documented_limits():
    c = SupervisorConfig(3000)
    assert c.hard_min_inc == um_to_inc(2_000)  # 167 mm
    assert c.hard_max_inc == um_to_inc(168_000)  # 333 mm
    assert c.rod_speed_limit_inc_s == um_to_inc(100_000)
    assert c.rod_force_limit_dN == 5000
    assert c.stale_limit_cycles == 3
    assert c.heartbeat_timeout_us == 250_000
    assert set(STOP_EMCY) <= set(STOP_TEXT)
    assert all(code in emcy_names.CODE_NAMES for code in STOP_EMCY.values())
    assert set(STOP_CATEGORY) == set(STOP_TEXT) - {STOP_NONE}


ISOLATED = {"fight_tolerance_um": 10**6, "rom_limits_urad": (3_000_000,) * 4}


def _check(meas, **config):
    """One check with the posture checks out of the way (one rod moved alone fits no rigid
    posture), unless the test configures them."""
    sup = Supervisor(SupervisorConfig(3000, **{**ISOLATED, **config}))
    return sup.check(meas), sup.stop_rod


def test_stale_feedback_stops_after_the_configured_cycles_not_before():
    meas = healthy()
    meas.fresh[1] = False
    meas.stale_cycles[1] = 2
    assert _check(meas) == (STOP_NONE, -1)
    meas.stale_cycles[1] = 3
    assert _check(meas) == (STOP_LOST_FEEDBACK, 1)


def test_a_silent_heartbeat_stops_after_its_timeout():
    meas = healthy()
    meas.heartbeat_age_us[3] = 250_000
    assert _check(meas) == (STOP_NONE, -1)
    meas.heartbeat_age_us[3] = 250_001
    assert _check(meas) == (STOP_LOST_FEEDBACK, 3)
    meas.heartbeat_age_us[3] = -1  # never heard
    assert _check(meas) == (STOP_LOST_FEEDBACK, 3)
    assert _check(meas, heartbeat_timeout_us=0) == (STOP_NONE, -1)  # no heartbeats configured


@pytest.mark.parametrize("edge", ["min", "max"])
def test_over_stroke_latches_outside_the_hard_stroke(edge):
    c = SupervisorConfig(3000)
    meas = healthy()
    meas.position_inc[2] = c.hard_min_inc if edge == "min" else c.hard_max_inc
    assert _check(meas) == (STOP_NONE, -1)
    meas.position_inc[2] += -1 if edge == "min" else 1
    assert _check(meas) == (STOP_OVER_STROKE, 2)


@pytest.mark.parametrize("sign", [1, -1])
def test_rod_speed_beyond_its_limit_stops(sign):
    limit = um_to_inc(100_000)
    meas = healthy()
    meas.velocity_inc_s[0] = sign * limit
    assert _check(meas) == (STOP_NONE, -1)
    meas.velocity_inc_s[0] = sign * (limit + 1)
    assert _check(meas) == (STOP_ROD_SPEED, 0)


def test_a_jump_faster_than_the_actuator_can_move_is_a_sensor_fault():
    meas = healthy()
    meas.velocity_inc_s[1] = um_to_inc(400_000) + 1
    assert _check(meas) == (STOP_SENSOR_JUMP, 1)
    meas.fresh[1] = False  # a stale rod's old rate says nothing new
    meas.stale_cycles[1] = 1
    assert _check(meas) == (STOP_ROD_SPEED, 1)


@pytest.mark.parametrize("sign", [1, -1])
def test_rod_force_beyond_its_limit_stops(sign):
    meas = healthy()
    meas.force_dN[3] = sign * 5000
    assert _check(meas) == (STOP_NONE, -1)
    meas.force_dN[3] = sign * 5001
    assert _check(meas) == (STOP_ROD_FORCE, 3)


def test_the_first_hazard_latches_and_stays_until_cleared():
    sup = Supervisor(SupervisorConfig(3000, **ISOLATED))
    meas = healthy()
    meas.force_dN[0] = 9000
    meas.state[2] = cia402.FAULT
    assert sup.check(meas) == STOP_DRIVE_NOT_ENABLED and sup.stop_rod == 2
    meas = healthy()
    assert sup.check(meas) == STOP_DRIVE_NOT_ENABLED  # latched
    assert sup.latches == 1
    sup.clear()
    assert sup.check(meas) == STOP_NONE


def test_soft_walls_shape_outward_torque_only():
    c = SupervisorConfig(3000)
    sup = Supervisor(c)
    meas = healthy()
    half = c.soft_zone_inc // 2
    meas.position_inc = [
        c.hard_max_inc - half,
        c.hard_max_inc - half,
        c.hard_min_inc + half,
        MID_INC,
    ]
    torques = [1000, -1000, -1000, 1000]
    sup.limit(torques, meas)
    # halfway into the outer zone, outward torque is halved; inward is free; mid-stroke free
    assert torques == [500, -1000, -500, 1000]
    assert sup.walled == [True, False, True, False]
    meas.position_inc[0] = c.hard_max_inc
    torques = [1000, 0, 0, 0]
    sup.limit(torques, meas)
    assert torques[0] == 0


def test_configuration_is_checked():
    with pytest.raises(ValueError):
        SupervisorConfig(3000, hard_min_inc=10, hard_max_inc=5)
    with pytest.raises(ValueError):
        SupervisorConfig(3000, rod_speed_limit_inc_s=um_to_inc(500_000))
    with pytest.raises(ValueError):
        SupervisorConfig(3000, stale_limit_cycles=0)


def test_supervisor_stops_on_a_drive_out_of_operation_enabled_and_latches():
    sup = Supervisor(SupervisorConfig(500))
    meas = healthy()
    assert sup.check(meas) == STOP_NONE
    meas.state[2] = cia402.QUICK_STOP_ACTIVE
    meas.state[3] = cia402.FAULT
    assert sup.check(meas) == STOP_DRIVE_NOT_ENABLED
    assert sup.stop_rod == 3  # the faulted drive is blamed before the one in quick stop
    meas.state = [cia402.OPERATION_ENABLED] * 4
    assert sup.check(meas) == STOP_DRIVE_NOT_ENABLED  # latched until cleared
    sup.clear()
    assert sup.check(meas) == STOP_NONE and sup.stop_rod == -1
    assert set(STOP_TEXT) >= {STOP_NONE, STOP_DRIVE_NOT_ENABLED}


def test_supervisor_limit_clamps_every_torque():
    sup = Supervisor(SupervisorConfig(300))
    torques = [1000, -1000, 299, -300]
    sup.limit(torques, healthy())
    assert torques == [300, -300, 299, -300]
    assert sup.limited == [True, True, False, False]


def test_overruns_in_a_row_stop_from_the_configured_count():
    assert _check(healthy()) == (STOP_NONE, -1)
    sup = Supervisor(SupervisorConfig(3000))
    assert sup.check(healthy(), overruns_in_row=1) == STOP_NONE  # host jitter: tolerated
    assert sup.check(healthy(), overruns_in_row=2) == STOP_OVERRUN and sup.stop_rod == -1
    assert STOP_EMCY[STOP_OVERRUN] == emcy.SUP_STEP_OVERRUN


# -- posture: range of motion, strap sag, force fight ------------------------------------------
DEG = 17453  # urad, floor


def _posture_check(posture_urad, force_dN=None, **config):
    meas = healthy(posture_urad)
    if force_dN is not None:
        meas.force_dN = list(force_dN)
    sup = Supervisor(SupervisorConfig(3000, **config))
    return sup.check(meas), sup


@pytest.mark.parametrize(
    "axis, limit_deg",
    [(0, 30), (0, -30), (1, 60), (1, -25), (2, 25), (2, -25)],
)
def test_each_axis_stops_just_past_its_own_limit_not_just_inside(axis, limit_deg):
    sign = 1 if limit_deg > 0 else -1
    inside = [0, 0, 0]
    past = [0, 0, 0]
    # 0.1 deg either side: FK on whole-um lengths is within 40 urad (firmware/kinematics.py)
    inside[axis] = limit_deg * DEG - sign * 1745
    past[axis] = limit_deg * DEG + sign * 1745
    assert _posture_check(tuple(inside))[0] == STOP_NONE
    code, sup = _posture_check(tuple(past))
    assert code == STOP_RANGE_OF_MOTION and sup.posture.axis_over == axis
    assert STOP_CATEGORY[code] == (CAT_HOLD, CAT_HOLD)


def test_the_corners_of_the_per_axis_box_are_outside_the_combined_range():
    # 70 % of every limit at once: each axis alone is inside, together they are not
    # (0.7^2 x 3 = 1.47); 57 % of each is inside (0.57^2 x 3 = 0.975)
    code, sup = _posture_check((21 * DEG, 42 * DEG, int(17.5 * DEG)))
    assert code == STOP_RANGE_OF_MOTION and sup.posture.axis_over == -1
    assert _posture_check((int(17.1 * DEG), int(34.2 * DEG), int(14.25 * DEG)))[0] == STOP_NONE


def test_strap_sag_is_seen_by_the_range_of_motion_check():
    # 59.5 deg of flexion from the rods; rods 2 and 3 (lengthened in flexion) under tension
    # of 100 N: their straps stretched 5 mm, the trunk is further flexed than the rods say
    posture = (0, int(59.5 * DEG), 0)
    assert _posture_check(posture)[0] == STOP_NONE
    code, sup = _posture_check(posture, force_dN=[1000, -1000, -1000, 1000])
    assert code == STOP_RANGE_OF_MOTION
    assert sup.posture.posture_urad[1] > 60 * DEG
    # a stiffer strap (as configured) sags less: inside again
    assert _posture_check(posture, [1000, -1000, -1000, 1000], strap_N_m=2_000_000)[0] == STOP_NONE


def test_a_wider_configuration_allows_the_papers_motion():
    limits = tuple(deg_to_urad(d) for d in PAPER_ROM_LIMITS_DEG)
    posture = (0, 70 * DEG, 0)  # beyond the lumbar norms; the rods still reach it
    assert _posture_check(posture)[0] == STOP_RANGE_OF_MOTION
    assert _posture_check(posture, rom_limits_urad=limits)[0] == STOP_NONE


def test_rods_that_fit_no_rigid_posture_stop_beyond_the_fight_tolerance():
    meas = healthy((0, 20 * DEG, 5 * DEG))
    meas.position_inc[1] += um_to_inc(12_000)  # rod 2 12 mm longer than the posture allows
    sup = Supervisor(SupervisorConfig(3000))
    sup.posture.update(meas)
    residual = sup.posture.residual_um
    assert 2_000 < residual < 6_000  # the other rods absorb part of it
    code = Supervisor(SupervisorConfig(3000, fight_tolerance_um=residual)).check(meas)
    assert code == STOP_NONE
    sup = Supervisor(SupervisorConfig(3000, fight_tolerance_um=residual - 1))
    assert sup.check(meas) == STOP_FORCE_FIGHT and sup.stop_rod == -1
    assert STOP_CATEGORY[STOP_FORCE_FIGHT] == (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF)


def test_the_posture_tracks_a_moving_trunk_with_one_step_a_cycle():
    sup = Supervisor(SupervisorConfig(3000))
    worst = 0
    for k in range(200):  # 0.4 s: flexion at 1 rad/s with lateral flexion at 0.5 rad/s
        posture = (0, 2000 * k, 1000 * k)
        sup.posture.update(healthy(posture))
        err = max(abs(a - b) for a, b in zip(sup.posture.posture_urad, posture, strict=True))
        worst = max(worst, err)
        assert sup.posture.residual_um < 200
    assert worst < 200  # urad


# -- sensor plausibility -------------------------------------------------------------------------
def _run(sup, cycles, edit=None, torques=(0, 0, 0, 0)):
    """Feed `cycles` cycles of healthy measurements (edited per cycle) through check and limit;
    returns (code, cycles run)."""
    for k in range(cycles):
        meas = healthy()
        meas.force_dN = [k * 7 % 11 - 5, k * 5 % 11 - 5, k * 3 % 11 - 5, k * 9 % 11 - 5]
        meas.position_inc = [p + k * 40 for p in meas.position_inc]  # all moving: 5 mm/s
        if edit is not None:
            edit(meas, k)
        code = sup.check(meas)
        if code != STOP_NONE:
            return code, k + 1
        t = list(torques)
        sup.limit(t, meas)
    return STOP_NONE, cycles


def test_a_stuck_load_cell_stops_after_the_configured_identical_readings():
    c = SupervisorConfig(3000)

    def stuck(meas, k):
        meas.force_dN[2] = 123

    code, cycles = _run(Supervisor(c), 200, stuck)
    # the first reading is the reference: stuck_cycles repeats of it after that
    assert (code, cycles) == (STOP_STUCK_LOAD_CELL, c.stuck_cycles + 1)
    assert _run(Supervisor(c), 200)[0] == STOP_NONE  # dither never repeats 2 in a row
    assert _run(Supervisor(SupervisorConfig(3000, stuck_cycles=30)), 30, stuck)[0] == STOP_NONE


def _tpdo2_every_10(velocity=0, torque=0, rod=1):
    def edit(meas, k):
        if k % 10 == 9:
            meas.tpdo2_fresh = [True] * 4
            meas.velocity_actual_inc_s[rod] = velocity
            meas.torque_actual_permille[rod] = torque

    return edit


def test_a_frozen_encoder_stops_when_the_drive_says_its_motor_turns():
    c = SupervisorConfig(3000)
    speed = c.frozen_speed_inc_s
    tpdo2 = _tpdo2_every_10(velocity=-speed)

    def frozen(meas, k):
        tpdo2(meas, k)
        if k >= 50:
            meas.position_inc[1] = NEUTRAL_INC + 50 * 40

    code, cycles = _run(Supervisor(c), 200, frozen)
    assert code == STOP_FROZEN_ENCODER and cycles == 60  # at the first TPDO2 of the run
    slow = _tpdo2_every_10(velocity=speed - 1)

    def frozen_slow(meas, k):
        slow(meas, k)
        if k >= 50:
            meas.position_inc[1] = NEUTRAL_INC + 50 * 40

    assert _run(Supervisor(c), 200, frozen_slow)[0] == STOP_NONE
    sup = Supervisor(c)
    assert _run(sup, 200, frozen)[0] == STOP_FROZEN_ENCODER
    assert STOP_CATEGORY[STOP_FROZEN_ENCODER] == (CAT_TORQUE_OFF, CAT_HOLD)
    assert [sup.stop_controlword(r) for r in range(4)] == [
        cia402.CONTROLWORD_ENABLE_OPERATION | cia402.CW_HALT,
        cia402.CONTROLWORD_DISABLE_VOLTAGE,
        cia402.CONTROLWORD_ENABLE_OPERATION | cia402.CW_HALT,
        cia402.CONTROLWORD_ENABLE_OPERATION | cia402.CW_HALT,
    ]


@pytest.mark.parametrize("sign", [1, -1])
def test_torque_actual_off_the_command_stops_just_past_the_tolerance(sign):
    c = SupervisorConfig(3000)
    tol = c.torque_tolerance_permille
    cmd = (0, 400, 0, 0)
    assert _run(Supervisor(c), 100, _tpdo2_every_10(torque=400 + sign * tol), cmd)[0] == STOP_NONE
    code, cycles = _run(Supervisor(c), 100, _tpdo2_every_10(torque=400 + sign * (tol + 1)), cmd)
    assert (code, cycles) == (STOP_TORQUE_IMPLAUSIBLE, 10)  # the first TPDO2 after 3 commands


def test_a_motor_producing_torque_of_the_opposite_sign_is_a_runaway():
    sup = Supervisor(SupervisorConfig(3000))
    code, _ = _run(sup, 100, _tpdo2_every_10(torque=-300), (0, 300, 0, 0))
    assert code == STOP_TORQUE_IMPLAUSIBLE and sup.stop_rod == 1
    assert sup.categories == [CAT_HOLD, CAT_TORQUE_OFF, CAT_HOLD, CAT_HOLD]


@pytest.mark.parametrize("sign", [1, -1])
def test_a_runaway_at_low_torque_stops_once_the_command_passes_the_floor(sign):
    """A reversed torque is found at any size above the floor (10 per mille), not only
    beyond the fixed tolerance (100): 2|c| off the command c, allowed |c| + floor."""
    c = SupervisorConfig(3000)
    floor = c.torque_floor_permille
    assert floor < c.torque_tolerance_permille
    at = sign * floor
    cmd = (0, at, 0, 0)
    assert _run(Supervisor(c), 100, _tpdo2_every_10(torque=-at), cmd)[0] == STOP_NONE
    cmd = (0, at + sign, 0, 0)
    code, cycles = _run(Supervisor(c), 100, _tpdo2_every_10(torque=-at - sign), cmd)
    assert (code, cycles) == (STOP_TORQUE_IMPLAUSIBLE, 10)
    # a healthy drive lags or saturates: between 0 and the command, never flagged
    for actual in (0, (at + sign) // 2, at + sign):
        cmd = (0, at + sign, 0, 0)
        assert _run(Supervisor(c), 100, _tpdo2_every_10(torque=actual), cmd)[0] == STOP_NONE


def test_a_load_cell_off_the_motor_torques_force_stops_on_the_second_sample():
    c = SupervisorConfig(3000)
    tol = c.load_cell_tolerance_dN
    cmd = (0, 400, 0, 0)
    force_dN = (400 * 2658 + 500) // 1000  # the screw's force of 400 per mille

    def offset(extra, samples):
        tpdo2 = _tpdo2_every_10(torque=400)

        def edit(meas, k):
            tpdo2(meas, k)
            dither = (k + 1) % 2  # never stuck; 0 on the TPDO2 cycles (k odd)
            meas.force_dN[1] = force_dN + (extra if k < 10 * samples else 0) + dither

        return edit

    assert _run(Supervisor(c), 100, offset(tol, 9), cmd)[0] == STOP_NONE
    assert _run(Supervisor(c), 100, offset(tol + 1, 1), cmd)[0] == STOP_NONE  # one sample
    code, cycles = _run(Supervisor(c), 100, offset(-tol - 1, 9), cmd)
    assert (code, cycles) == (STOP_LOAD_CELL_MISMATCH, 20)
    assert STOP_CATEGORY[code] == (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF)


# -- categories and resets -----------------------------------------------------------------------
def test_categories_map_to_cia402_controlwords():
    sup = Supervisor(SupervisorConfig(3000, **ISOLATED))
    meas = healthy()
    meas.force_dN[0] = 6000
    assert sup.check(meas) == STOP_ROD_FORCE
    assert [sup.stop_controlword(r) for r in range(4)] == [cia402.CONTROLWORD_QUICK_STOP] * 4
    sup = Supervisor(SupervisorConfig(3000))
    meas = healthy()
    meas.position_inc[0] = sup.config.hard_max_inc + 1
    assert sup.check(meas) == STOP_OVER_STROKE
    halt = cia402.CONTROLWORD_ENABLE_OPERATION | cia402.CW_HALT
    assert [sup.stop_controlword(r) for r in range(4)] == [halt] * 4


def test_category_1_switches_the_torque_off_only_once_the_rod_is_seen_at_rest():
    sup = Supervisor(SupervisorConfig(3000, **ISOLATED))
    c = sup.config
    meas = healthy()
    meas.force_dN[0] = 6000
    assert sup.check(meas) == STOP_ROD_FORCE
    quick, off = cia402.CONTROLWORD_QUICK_STOP, cia402.CONTROLWORD_DISABLE_VOLTAGE
    meas.velocity_inc_s = [c.rest_speed_inc_s + 1, c.rest_speed_inc_s, 0, -c.rest_speed_inc_s]
    meas.fresh = [True, True, False, True]  # rod 3's feedback is stale: no evidence of rest
    words = [[sup.stop_controlword(r, meas) for r in range(4)] for _ in range(c.rest_cycles)]
    assert words[:-1] == [[quick] * 4] * (c.rest_cycles - 1)
    assert words[-1] == [quick, off, quick, off]
    meas.velocity_inc_s[3] = 10 * c.rest_speed_inc_s  # once off, it stays off
    assert sup.stop_controlword(3, meas) == off
    # a rod that moves again restarts its count
    meas.velocity_inc_s[0] = 0
    for _ in range(c.rest_cycles - 1):
        assert sup.stop_controlword(0, meas) == quick
    meas.velocity_inc_s[0] = -c.rest_speed_inc_s - 1
    assert sup.stop_controlword(0, meas) == quick
    meas.velocity_inc_s[0] = 0
    for _ in range(c.rest_cycles - 1):
        assert sup.stop_controlword(0, meas) == quick
    assert sup.stop_controlword(0, meas) == off
    assert sup.stop_controlword(2) == quick  # no measurements: the quick stop stays
    sup.clear()
    assert sup.released == [False] * 4


def test_a_stop_that_does_not_slow_a_rod_down_switches_its_torque_off():
    sup = Supervisor(SupervisorConfig(3000))
    c = sup.config
    meas = healthy()
    meas.position_inc[1] = c.hard_max_inc + 1
    assert sup.check(meas) == STOP_OVER_STROKE  # category 2 for all: halt
    halt = cia402.CONTROLWORD_ENABLE_OPERATION | cia402.CW_HALT
    meas.velocity_inc_s = [10_000, -10_000, 0, 0]  # speeds at the stop
    assert [sup.stop_controlword(r, meas) for r in range(4)] == [halt] * 4
    meas.velocity_inc_s = [10_000 + c.stop_overspeed_inc_s, -10_001 - c.stop_overspeed_inc_s, 0, 0]
    assert [sup.stop_controlword(r, meas) for r in range(4)] == [
        halt,
        cia402.CONTROLWORD_DISABLE_VOLTAGE,
        halt,
        halt,
    ]
    meas.velocity_inc_s = [0] * 4
    assert sup.stop_controlword(1, meas) == cia402.CONTROLWORD_DISABLE_VOLTAGE  # it stays off
    assert sup.categories == [2, 0, 2, 2] and sup.escalations == 1


def test_a_reset_is_refused_while_the_cause_persists():
    sup = Supervisor(SupervisorConfig(3000))
    meas = healthy()
    meas.force_dN[2] = 5001
    assert sup.check(meas) == STOP_ROD_FORCE
    assert sup.cause_persists(meas)
    meas.force_dN[2] = 5000
    assert not sup.cause_persists(meas)
    # a stuck load cell persists while its readings keep repeating
    sup = Supervisor(SupervisorConfig(3000))

    def stuck(meas, k):
        meas.force_dN[0] = 77

    assert _run(sup, 100, stuck)[0] == STOP_STUCK_LOAD_CELL
    meas = healthy()
    meas.force_dN[0] = 77
    sup.observe(meas)
    assert sup.cause_persists(meas)
    meas.force_dN[0] = 78
    sup.observe(meas)
    assert not sup.cause_persists(meas)


def test_every_reset_after_a_position_jump_is_refused_until_re_homed():
    """An offset left by a jump shows in the residual at a quarter of its size: a posture
    that fits perfectly at rest is no evidence the encoder is right again."""
    sup = Supervisor(SupervisorConfig(3000))
    meas = healthy()
    meas.velocity_inc_s[1] = sup.config.max_physical_speed_inc_s + 1
    assert sup.check(meas) == STOP_SENSOR_JUMP
    meas = healthy()
    sup.observe(meas)
    assert sup.posture.residual_um <= sup.config.fight_tolerance_um
    assert sup.cause_persists(meas)


def test_a_rod_stopped_beyond_its_hard_stroke_may_only_come_back():
    sup = Supervisor(SupervisorConfig(3000, **ISOLATED))
    hard = sup.config.hard_max_inc
    meas = healthy()
    meas.position_inc[3] = hard + 100
    assert sup.check(meas) == STOP_OVER_STROKE
    assert not sup.cause_persists(meas)  # at rest beyond the limit: the way back is a reset
    sup.accept_reset(meas)
    assert sup.stroke_allowance_inc == [0, 0, 0, 100]
    meas.position_inc[3] = hard + 60
    assert sup.check(meas) == STOP_NONE  # coming back
    assert sup.stroke_allowance_inc[3] == 60  # the allowance shrinks with it
    meas.position_inc[3] = hard + 61
    assert sup.check(meas) == STOP_OVER_STROKE  # one increment further out again


def test_a_posture_stopped_beyond_the_range_may_only_come_back():
    sup = Supervisor(SupervisorConfig(3000))
    beyond = healthy((0, 61 * DEG, 0))
    assert sup.check(beyond) == STOP_RANGE_OF_MOTION
    sup.observe(beyond)
    sup.accept_reset(beyond)
    sup.restart()
    assert sup.check(healthy((0, int(60.5 * DEG), 0))) == STOP_NONE
    assert sup.check(healthy((0, int(60.8 * DEG), 0))) == STOP_RANGE_OF_MOTION


def test_emcy_codes_of_the_new_hazards_and_the_firmware_without_the_name_table():
    codes = [STOP_EMCY[c] for c in sorted(STOP_EMCY)]
    assert len(set(codes)) == len(codes) - 1  # one code each; two for a drive's fault
    for code in codes:
        assert 0xFF01 <= code <= 0xFF0F and code in emcy.ERROR_REGISTER_BITS
    assert not hasattr(emcy, "CODES") and not hasattr(emcy, "CODE_NAMES")


def test_lost_feedback_refuses_a_reset_until_the_rod_is_heard_again():
    sup = Supervisor(SupervisorConfig(3000))
    meas = healthy()
    meas.fresh[2] = False
    meas.stale_cycles[2] = 3
    assert sup.check(meas) == STOP_LOST_FEEDBACK
    assert sup.cause_persists(meas)
    assert not sup.cause_persists(healthy())
