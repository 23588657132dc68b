"""The supervisor's checks and limits, one hazard at a time, on the measurements it sees.

Each check latches the first stop with its rod; detection happens in the cycle whose
measurements show the hazard (or after the configured number of stale cycles). Limits
shape commands without latching anything.
"""

import pytest

from firmware.cycle import RodMeasurements
from firmware.supervisor import (
    STOP_DRIVE_NOT_ENABLED,
    STOP_EMCY,
    STOP_LOST_FEEDBACK,
    STOP_NONE,
    STOP_OVER_STROKE,
    STOP_OVERRUN,
    STOP_ROD_FORCE,
    STOP_ROD_SPEED,
    STOP_SENSOR_JUMP,
    STOP_TEXT,
    Supervisor,
    SupervisorConfig,
    um_to_inc,
)
from protocol import cia402, emcy, units

MID_INC = units.rod_length_um_to_inc(250_000)


def healthy():
    meas = RodMeasurements()
    meas.sample_us = 1_000_000
    meas.state = [cia402.OPERATION_ENABLED] * 4
    meas.fresh = [True] * 4
    meas.heartbeat_age_us = [10_000] * 4
    meas.position_inc = [MID_INC] * 4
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
    assert all(code in emcy.CODE_NAMES for code in STOP_EMCY.values())


def _check(meas, **config):
    sup = Supervisor(SupervisorConfig(3000, **config))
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
    sup = Supervisor(SupervisorConfig(3000))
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
