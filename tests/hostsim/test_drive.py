"""Emulated CiA 402 drive, driven frame by frame like a golden exchange."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hostsim.drive import power_stage
from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.independent import IndependentRodPlant
from protocol import cia402, emcy, ids, nmt, pdo
from protocol.frame import Frame

SYNC = Frame(ids.SYNC)


def _drive(config=None):
    plant = IndependentRodPlant()
    drive = Cia402Drive(1, 0, plant, np.random.default_rng(0), config or DriveConfig())
    return drive, plant


def _boot(drive):
    out = drive.step(drive.config.boot_time_us)
    assert [f.can_id for f in out] == [ids.heartbeat_id(1)]
    assert out[0].data == b"\x00"  # boot-up
    drive.receive(nmt.command_frame(nmt.CMD_START), 30_000)
    return 30_000


def _cycle(drive, t, controlword=None, torque=0):
    """Send an RPDO (if given) then a SYNC 2 ms later; returns the TPDO1 fields."""
    if controlword is not None:
        drive.receive(pdo.pack_rpdo1(1, controlword, torque), t)
    t += 2000
    drive.receive(SYNC, t)
    frames = drive.step(t)
    tpdo1 = [f for f in frames if f.can_id == ids.tpdo1_id(1)]
    assert len(tpdo1) == 1
    return t, pdo.unpack_tpdo1(tpdo1[0]), frames


def test_silent_until_boot_then_preoperational_heartbeats():
    drive, _ = _drive()
    assert drive.step(0) == []
    assert drive.next_step_us() == drive.config.boot_time_us
    _boot(drive)
    t = drive.next_step_us()
    hb = drive.step(t)
    assert hb[0].data == bytes([nmt.STATE_OPERATIONAL])


def test_no_pdo_before_nmt_start():
    drive, _ = _drive()
    drive.step(drive.config.boot_time_us)
    drive.receive(SYNC, 25_000)
    assert [f for f in drive.step(25_000) if f.can_id == ids.tpdo1_id(1)] == []


def test_enable_sequence_and_torque_applied_at_next_sync_only():
    drive, plant = _drive()
    t = _boot(drive)
    t, (sw, _, _), _ = _cycle(drive, t)
    assert cia402.state_from_statusword(sw) == cia402.SWITCH_ON_DISABLED
    t, (sw, _, _), _ = _cycle(drive, t, cia402.CONTROLWORD_SHUTDOWN)
    assert cia402.state_from_statusword(sw) == cia402.READY_TO_SWITCH_ON
    t, (sw, _, _), _ = _cycle(drive, t, cia402.CONTROLWORD_SWITCH_ON)
    assert cia402.state_from_statusword(sw) == cia402.SWITCHED_ON
    t, (sw, _, _), _ = _cycle(drive, t, cia402.CONTROLWORD_ENABLE_OPERATION)
    assert cia402.state_from_statusword(sw) == cia402.OPERATION_ENABLED
    assert sw & cia402.SW_FOLLOWING_COMMAND
    # a torque target received now is not applied before the next SYNC
    drive.receive(pdo.pack_rpdo1(1, cia402.CONTROLWORD_ENABLE_OPERATION, 500), t + 500)
    plant.advance_to(t + 1500)
    assert drive.stage.current_ref_A == 0.0
    t, _, _ = _cycle(drive, t)
    assert drive.stage.current_ref_A == pytest.approx(0.5 * 0.094 / 53.8e-3)


def test_torque_target_limited_by_max_torque_and_flagged():
    drive, _ = _drive(DriveConfig(od_overrides={(0x6072, 0): 1000}))
    t = _boot(drive)
    for cw in (cia402.CONTROLWORD_SHUTDOWN, cia402.CONTROLWORD_ENABLE_OPERATION):
        t, _, _ = _cycle(drive, t, cw)
    t, _, _ = _cycle(drive, t, cia402.CONTROLWORD_ENABLE_OPERATION, 2500)
    t, (sw, _, _), _ = _cycle(drive, t, cia402.CONTROLWORD_ENABLE_OPERATION, 2500)
    assert drive.stage.current_ref_A == pytest.approx(0.094 / 53.8e-3)
    assert sw & cia402.SW_INTERNAL_LIMIT


def test_rpdo_timeout_sends_emcy_and_quick_stops():
    drive, _ = _drive(DriveConfig(od_overrides={(0x1400, 5): 5}))
    t = _boot(drive)
    for cw in (cia402.CONTROLWORD_SHUTDOWN, cia402.CONTROLWORD_ENABLE_OPERATION):
        t, _, _ = _cycle(drive, t, cw)
    t, (sw, _, _), _ = _cycle(drive, t, cia402.CONTROLWORD_ENABLE_OPERATION, 100)
    assert cia402.state_from_statusword(sw) == cia402.OPERATION_ENABLED
    states = []
    emcys = []
    for _ in range(5):
        t, (sw, _, _), frames = _cycle(drive, t)
        states.append(cia402.state_from_statusword(sw))
        emcys += [emcy.parse_emcy(f) for f in frames if f.can_id == ids.emcy_id(1)]
    assert len(emcys) == 1 and emcys[0][0] == emcy.RPDO_TIMEOUT
    # at rest the quick stop holds there: QUICK STOP ACTIVE (option code 6, the set-up's)
    assert states[-1] == cia402.QUICK_STOP_ACTIVE
    assert drive.stage.mode == power_stage.BRAKE
    assert cia402.OPERATION_ENABLED in states[:2]


def test_nmt_reset_node_reboots_with_a_new_bootup():
    drive, _ = _drive()
    t = _boot(drive)
    drive.receive(nmt.command_frame(nmt.CMD_RESET_NODE, 1), t)
    assert drive.step(t) == []
    out = drive.step(drive.next_step_us())
    assert out[0].data == b"\x00"


def test_nmt_for_another_node_is_ignored():
    drive, _ = _drive()
    t = _boot(drive)
    drive.receive(nmt.command_frame(nmt.CMD_STOP, 2), t)
    assert drive.nmt_state == nmt.STATE_OPERATIONAL


@given(
    st.integers(0, 0x1FFFFFFF),
    st.binary(max_size=8),
    st.booleans(),
    st.booleans(),
    st.booleans(),
)
def test_garbage_frames_never_raise(can_id, data, remote, extended, fd):
    drive, _ = _drive()
    t = _boot(drive)
    if not extended:
        can_id &= 0x7FF
    frame = Frame(can_id, data, is_remote=remote, is_extended=extended, is_fd=fd)
    before = drive.rejected_frames
    drive.receive(frame, t)
    drive.step(t + 1)
    if extended or remote or fd:
        assert drive.rejected_frames == before + 1


def test_tpdo1_carries_the_drives_own_sensors_latched_at_the_sync():
    drive, plant = _drive()
    t = _boot(drive)
    t, (sw, position, force), _ = _cycle(drive, t)
    latched = drive.telemetry()["latched"]
    assert (latched["statusword"], latched["position_inc"], latched["force_dN"]) == (
        sw,
        position,
        force,
    )
    assert latched["time_us"] == t and latched["state"] == cia402.SWITCH_ON_DISABLED
    assert position == drive.encoder.last and force == drive.load_cell.last
    # a sensor fault set on the drive's sensor shows on the wire: the hook is the drive's path
    drive.encoder.fault = lambda value, sensor: value + 777
    drive.load_cell.fault = lambda value, sensor: -5
    t, (_, faulty_position, faulty_force), _ = _cycle(drive, t)
    assert faulty_position == position + 777  # the plant is at rest with the bridge off
    assert faulty_force == -5


def test_load_cell_draws_from_the_drives_rng_as_before():
    # the load cell is the only consumer of the drive's rng: its bias is the first draw,
    # so a seed gives the same bias (and CAN log) as when the drive drew it itself
    drive, _ = _drive()
    bias_sd_N = drive.config.load_cell_bias_N
    assert drive.load_cell.bias_N == pytest.approx(
        bias_sd_N * np.random.default_rng(0).standard_normal()
    )


def test_sensors_outlive_an_nmt_reset_node():
    drive, _ = _drive()
    t = _boot(drive)
    t, _, _ = _cycle(drive, t)
    assert drive.telemetry()["latched"] is not None
    encoder, load_cell = drive.encoder, drive.load_cell
    drive.encoder.fault = lambda value, sensor: 42
    drive.receive(nmt.command_frame(nmt.CMD_RESET_NODE, 1), t)
    drive.step(t)
    t = drive.next_step_us()
    drive.step(t)  # boot-up again
    drive.receive(nmt.command_frame(nmt.CMD_START), t)
    assert drive.encoder is encoder and drive.load_cell is load_cell
    assert drive.telemetry()["latched"] is None  # the feedback of before the reset is gone
    t, (_, position, _), _ = _cycle(drive, t)
    assert position == 42


def test_telemetry_tells_state_faults_and_rejected_frames():
    drive, _ = _drive()
    tele = drive.telemetry()
    assert tele["nmt_state"] == "initialising" and tele["latched"] is None
    assert tele["cia402_state"] == "NOT READY TO SWITCH ON"
    t = _boot(drive)
    for cw in (cia402.CONTROLWORD_SHUTDOWN, cia402.CONTROLWORD_ENABLE_OPERATION):
        t, (sw, _, _), _ = _cycle(drive, t, cw)
    tele = drive.telemetry()
    assert tele["nmt_state"] == "operational"
    assert tele["cia402_state"] == "OPERATION ENABLED"
    assert tele["statusword"] == sw == drive.statusword()
    assert tele["power_stage"] == "torque"
    assert tele["error_code"] == emcy.NO_ERROR and tele["emcy_sent"] == []
    assert tele["sync_count"] == 2 and tele["sensor_faults"] == []
    drive.receive(Frame(ids.SYNC, b"\x01\x02"), t)  # SYNC with too long a counter
    drive.inject_fault(emcy.OVER_CURRENT, t)
    drive.step(t)
    drive.load_cell.fault = lambda value, sensor: 0
    tele = drive.telemetry()
    assert tele["rejected_frames"] == 1
    assert tele["cia402_state"] in ("FAULT REACTION ACTIVE", "FAULT")
    assert tele["fault_code"] == tele["error_code"] == emcy.OVER_CURRENT
    assert tele["persisting_faults"] == [emcy.OVER_CURRENT]
    assert tele["emcy_sent"] == [(t, emcy.OVER_CURRENT)]
    assert tele["error_register"] == drive.device.error_register() != 0
    assert tele["sensor_faults"] == ["load_cell"]
    drive.clear_fault(emcy.OVER_CURRENT)
    assert drive.telemetry()["persisting_faults"] == []
