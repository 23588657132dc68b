"""The controller's lifecycle and timing robustness, pinned by scripted frame exchanges.

Uses the scripted drives and the event loop of test_controller_scripted.py (the same node
interface only: receive / step / next_step_us and the documented attributes). Covers:
a late step (a late cycle is skipped and counted, never replayed, and the SYNC grid
holds), heartbeat_period_ms=0 (no heartbeat) and the configuration checks, the wrapping
32-bit timebase (a controller whose timer starts just before 2^31 or 2^32 us behaves frame
for frame like one that starts at 0), a drive dropping out (boot-up, NMT state), the way
out of FAILED, and forged or unexpected frames (ignored and counted per reason).
Times are integer microseconds; host times unless a name says "stamp".
"""

from itertools import pairwise

import pytest
from test_controller_scripted import (
    BOOT_US,
    CYCLE_US,
    DEADLINE_US,
    NODES,
    SDO_LATENCY_US,
    SETUP,
    HoldReference,
    Rig,
    ScriptedDrive,
    assert_never_started,
    expected_sdo_requests,
    make_rig,
    running_rig,
)

from firmware.canopen_master import (
    IGNORED_FOREIGN_MASTER,
    IGNORED_SDO_MISMATCH,
    IGNORED_SDO_UNEXPECTED,
    IGNORED_UNKNOWN_NODE,
    CanopenMaster,
)
from firmware.controller import (
    PHASE_BOOT,
    PHASE_ENABLE,
    PHASE_FAILED,
    PHASE_RUN,
    PHASE_STOPPED,
    ControllerConfig,
    ControllerNode,
)
from firmware.cycle import RodMeasurements
from firmware.int32 import INT32_MAX
from firmware.supervisor import STOP_LOST_FEEDBACK, SupervisorConfig
from firmware.timebase import ticks_us
from hostsim.tuning import design_pd
from protocol import cia402, contract, emcy, ids, nmt, pdo, sdo

CONTROLLER = ids.CONTROLLER_NODE_ID


class OffsetClock(ControllerNode):
    """The controller whose timer reads host time + offset_us: an MCU that has been up for
    a while when the run starts. The host's times stay those of the plain rig."""

    offset_us = 0

    def receive(self, frame, now_us):
        return super().receive(frame, now_us + self.offset_us)

    def step(self, now_us):
        return super().step(now_us + self.offset_us)

    def next_step_us(self):
        t = super().next_step_us()
        return None if t is None else t - self.offset_us


def rig_with(offset_us=0, drives=None, **config):
    reference = HoldReference()
    controller = OffsetClock(ControllerConfig(design_pd(), reference, **config))
    controller.offset_us = offset_us
    rig = Rig(controller, drives or [ScriptedDrive(n) for n in NODES])
    rig.reference = reference
    return rig


def rpdo1_between(rig, t_from, t_to):
    rpdo_ids = {ids.rpdo1_id(n) for n in NODES}
    return [(t, f) for t, f in rig.sent if t_from <= t < t_to and f.can_id in rpdo_ids]


def stall(rig, late_us):
    """Nothing runs until late_us after the controller's next SYNC slot (the host, or the
    controller's CPU, was busy); returns that instant."""
    t = rig.sync_times()[-1] + CYCLE_US + late_us
    rig.now_us = t
    return t


# -- a late step -----------------------------------------------------------------------------
def test_a_step_100_ms_late_sends_one_sync_and_skips_the_missed_cycles():
    rig = running_rig()
    controller = rig.controller
    t0 = rig.sync_times()[0]
    n_sync = len(rig.sync_times())
    cycles = controller.cycles_run
    overruns = controller.overruns
    t_late = stall(rig, 100_000)  # 50 slots passed; t_late is itself a slot of the grid
    rig.run_until(t_late + CYCLE_US - 1)
    assert rig.sync_times()[n_sync:] == [t_late]  # one SYNC, not a burst of 51
    assert controller.cycles_run == cycles + 1  # one control cycle: the one of that SYNC
    assert len(rpdo1_between(rig, t_late, t_late + CYCLE_US)) == 4
    assert controller.overruns == overruns + 50  # the skipped slots, counted
    rig.run_cycles(10)
    syncs = rig.sync_times()
    assert all((t - t0) % CYCLE_US == 0 for t in syncs)  # still the original grid
    assert {b - a for a, b in pairwise(syncs[n_sync:])} == {CYCLE_US}
    for drive in rig.drives:  # one RPDO1 per cycle that had a SYNC, none replayed
        assert len(drive.rpdo1) == drive.sync_count


@pytest.mark.parametrize(
    "late_us, served",
    [(1, True), (DEADLINE_US // 3, True), (DEADLINE_US // 3 + 1, False), (CYCLE_US - 1, False)],
)
def test_a_late_slot_is_served_within_the_limit_else_skipped(late_us, served):
    rig = running_rig()
    controller = rig.controller
    n_sync = len(rig.sync_times())
    slot = rig.sync_times()[-1] + CYCLE_US
    overruns = controller.overruns
    t_late = stall(rig, late_us)
    rig.run_until(slot + CYCLE_US + DEADLINE_US)
    if served:  # sent late, but its cycle keeps the slot's time: the next is on the grid
        assert rig.sync_times()[n_sync:] == [t_late, slot + CYCLE_US]
        assert controller.overruns == overruns
    else:  # too late for its TPDO1s: skipped, counted, the next slot comes on time
        assert rig.sync_times()[n_sync:] == [slot + CYCLE_US]
        assert controller.overruns == overruns + 1
    assert controller.phase == PHASE_RUN


def test_a_late_heartbeat_is_sent_once_and_its_grid_kept():
    rig = running_rig()
    beats = [t for t, _f in rig.sent_ids(ids.heartbeat_id(CONTROLLER))]
    t_late = stall(rig, 350_000)  # three and a half heartbeat periods
    rig.run_until(t_late + 250_000)
    late = [t for t, _f in rig.sent_ids(ids.heartbeat_id(CONTROLLER))][len(beats) :]
    period = contract.HEARTBEAT_PERIOD_MS * 1000
    assert late[0] == t_late and late[1] > t_late
    assert all((t - beats[0]) % period == 0 for t in late[1:])
    assert {b - a for a, b in pairwise(late[1:])} == {period}


# -- heartbeat 0 and the configuration checks ------------------------------------------------
def test_heartbeat_period_0_produces_and_watches_no_heartbeat():
    rig = rig_with(heartbeat_period_ms=0)
    rig.run_to_phase(PHASE_RUN)
    rig.run_cycles(600)  # 1.2 s, beyond any heartbeat consumer time
    assert rig.controller.phase == PHASE_RUN
    assert rig.sent_ids(ids.heartbeat_id(CONTROLLER)) == []
    for drive in rig.drives:
        assert drive.od.get(0x1017) == 0  # no producer
        assert drive.od.get(0x1016, 1) == CONTROLLER << 16  # consumer time 0: not watched
        assert drive.next_heartbeat_us is None  # so the drives went silent after boot
    assert rig.controller.config.supervisor.heartbeat_timeout_us == 0
    assert {b - a for a, b in pairwise(rig.sync_times())} == {CYCLE_US}


def test_default_heartbeat_timeout_follows_the_period():
    config = ControllerConfig(design_pd(), HoldReference(), heartbeat_period_ms=200)
    assert config.supervisor.heartbeat_timeout_us == contract.consumer_time_ms(200) * 1000


@pytest.mark.parametrize(
    "options, name",
    [
        ({"cycle_us": 0}, "cycle_us"),
        ({"cycle_us": 199}, "cycle_us"),
        ({"cycle_us": 1_000_001}, "cycle_us"),
        ({"cycle_us": 2000.0}, "cycle_us"),
        ({"deadline_us": 0}, "deadline_us"),
        ({"deadline_us": CYCLE_US}, "deadline_us"),
        ({"heartbeat_period_ms": -1}, "heartbeat_period_ms"),
        ({"heartbeat_period_ms": 26215}, "heartbeat_period_ms"),
        ({"node_id": 0}, "node_id"),
        ({"node_id": 128}, "node_id"),
        ({"node_id": 3}, "node_id"),
        ({"sync_late_limit_us": -1}, "sync_late_limit_us"),
        ({"sync_late_limit_us": DEADLINE_US}, "sync_late_limit_us"),
        ({"sync_counter_overflow": 1}, "sync_counter_overflow"),
        ({"heartbeat_period_ms": 0, "supervisor": SupervisorConfig(3000)}, "heartbeat"),
    ],
)
def test_configuration_out_of_range_is_refused_by_name(options, name):
    with pytest.raises(ValueError, match=name):
        ControllerConfig(design_pd(), HoldReference(), **options)


def test_configuration_at_its_edges_is_accepted():
    ControllerConfig(design_pd(), HoldReference(), cycle_us=200, deadline_us=199)
    ControllerConfig(design_pd(), HoldReference(), heartbeat_period_ms=26214, node_id=127)


# -- the wrapping timebase -------------------------------------------------------------------
WRAPS = {"int32": 1 << 31, "timer": 1 << 32}
# host times of the wrap: in the set-up; inside SYNC 0's cycle and inside SYNC 7's (both
# with drive 2's TPDO1 missing, so their control runs at the deadline, across the wrap);
# between SYNC 98's sample (200.39 ms; drive 2's TPDO1 missing, so its control runs at the
# deadline) and the drives' heartbeats at 201.01..201.04 ms, which that control takes in
WRAP_AT = {"configure": 1_700, "enable": 5_000, "run": 19_000, "heartbeat": 200_700}


def _exchange(rig, end_us, silent_drive_at=None):
    rig.drives[1].tpdo1_hook = lambda n, frame: None if n % 7 == 0 else frame
    rig.run_until(end_us if silent_drive_at is None else silent_drive_at)
    if silent_drive_at is not None:
        rig.drives[2].next_heartbeat_us = None  # drive 3's heartbeat stops
        rig.run_until(end_us)
    return rig.sent


@pytest.mark.parametrize("where", list(WRAP_AT))
@pytest.mark.parametrize("wrap", list(WRAPS))
def test_a_timer_wrap_changes_nothing_frame_for_frame(wrap, where):
    offset = WRAPS[wrap] - WRAP_AT[where]  # the controller's timer crosses 2^31 or 2^32 there
    plain = make_rig()
    wrapped = rig_with(offset_us=offset)
    end = 700_000
    silent_at = 300_000  # then the heartbeat check must fire, after the wrap, as in plain
    assert _exchange(wrapped, end, silent_at) == _exchange(plain, end, silent_at)
    assert plain.controller.stale_rods > 20  # the deadline path did run
    for rig in (plain, wrapped):
        assert rig.controller.phase == PHASE_STOPPED
        assert rig.controller.supervisor.stop_code == STOP_LOST_FEEDBACK
        assert rig.controller.supervisor.stop_rod == 2
    syncs = wrapped.sync_times()
    assert {b - a for a, b in pairwise(syncs)} == {CYCLE_US}  # SYNC seamless across it
    beats = [t for t, _f in wrapped.sent_ids(ids.heartbeat_id(CONTROLLER))]
    assert {b - a for a, b in pairwise(beats)} == {contract.HEARTBEAT_PERIOD_MS * 1000}
    # the stop came one consumer time after drive 3's last heartbeat, not at the wrap
    t_stop = min(t for t, f in wrapped.sent if f.can_id == ids.emcy_id(CONTROLLER))
    last_beat = max(range(BOOT_US + 30, silent_at, contract.HEARTBEAT_PERIOD_MS * 1000))
    assert 250_000 < t_stop - last_beat <= 250_000 + CYCLE_US + DEADLINE_US


@pytest.mark.parametrize("wrap", list(WRAPS))
def test_an_sdo_timeout_across_the_wrap_fails_at_its_deadline(wrap):
    t_request = BOOT_US + 40  # when the controller sends drive 2 its first request
    rig = rig_with(offset_us=WRAPS[wrap] - t_request - 20_000)  # wraps 20 ms after it
    rig.drives[1].answer_sdo = False
    rig.run_until(t_request + contract.SDO_TIMEOUT_US - 1)
    assert rig.controller.phase != PHASE_FAILED
    assert rig.controller.next_step_us() == t_request + contract.SDO_TIMEOUT_US
    rig.run_until(t_request + contract.SDO_TIMEOUT_US)
    assert rig.controller.phase == PHASE_FAILED
    assert rig.controller.master.config_error == (2, 0x1000, 0, sdo.ABORT_TIMEOUT)


# -- a drive dropping out --------------------------------------------------------------------
def _assert_stopped_at_next_cycle(rig, rod):
    controller = rig.controller
    n = rig.drives[0].sync_count - 1
    assert controller.phase == PHASE_STOPPED
    assert controller.supervisor.stop_code == STOP_LOST_FEEDBACK
    assert controller.supervisor.stop_rod == rod
    for drive in rig.drives:
        _n, _t, cw, torque = drive.rpdo1_of_cycle(n)
        assert cw == cia402.CONTROLWORD_QUICK_STOP and torque == 0
    codes = [f.data[0] | f.data[1] << 8 for _t, f in rig.sent_ids(ids.emcy_id(CONTROLLER))]
    assert codes == [emcy.SUP_LOST_COMMUNICATION]
    assert "drive %d dropped out" % (rod + 1) in controller.stop_reason


def test_a_drive_that_boots_again_while_running_is_a_lost_drive():
    rig = running_rig()
    t_next = rig.sync_times()[-1] + CYCLE_US
    rig.inject(t_next - 900, nmt.heartbeat_frame(2, nmt.STATE_BOOTUP))  # its TPDO1s go on
    rig.run_cycles(1)
    _assert_stopped_at_next_cycle(rig, 1)
    assert "boot-up" in rig.controller.stop_reason


@pytest.mark.parametrize("state", [nmt.STATE_STOPPED, nmt.STATE_PRE_OPERATIONAL])
def test_a_drive_leaving_nmt_operational_while_running_is_a_lost_drive(state):
    rig = running_rig()
    rig.run_until(rig.now_us + 200_000)  # past an operational heartbeat of every drive
    rig.run_cycles(1)
    assert rig.controller.phase == PHASE_RUN
    t_next = rig.sync_times()[-1] + CYCLE_US
    rig.inject(t_next - 900, nmt.heartbeat_frame(4, state))
    rig.run_cycles(1)
    _assert_stopped_at_next_cycle(rig, 3)
    assert "0x%02X" % state in rig.controller.stop_reason


def test_a_drive_that_boots_again_while_enabling_is_a_lost_drive():
    rig = make_rig(follow=False)  # the drives stay SWITCH ON DISABLED: ENABLE for ever
    rig.run_until(100_000)
    assert rig.controller.phase == PHASE_ENABLE
    t_next = rig.sync_times()[-1] + CYCLE_US
    rig.inject(t_next - 900, nmt.heartbeat_frame(3, nmt.STATE_BOOTUP))
    rig.run_cycles(1)
    _assert_stopped_at_next_cycle(rig, 2)


def test_a_pre_operational_heartbeat_still_in_flight_at_the_start_is_no_drop_out():
    master = CanopenMaster()
    for node in NODES:
        master.on_frame(nmt.heartbeat_frame(node, nmt.STATE_BOOTUP), 10)
    master.start_frame()
    master.on_frame(nmt.heartbeat_frame(1, nmt.STATE_PRE_OPERATIONAL), 20)  # sent before it
    assert master.lost_drive() == -1
    master.on_frame(nmt.heartbeat_frame(1, nmt.STATE_OPERATIONAL), 30)
    assert master.lost_drive() == -1
    master.on_frame(nmt.heartbeat_frame(1, nmt.STATE_PRE_OPERATIONAL), 40)
    assert master.lost_drive() == 0


def test_forged_heartbeats_before_boot_do_not_start_the_configuration():
    rig = make_rig()
    for drive in rig.drives:
        drive.next_heartbeat_us = None  # the real drives have not booted yet
    for node in NODES:
        rig.inject(500 + node, nmt.heartbeat_frame(node, nmt.STATE_OPERATIONAL))
    rig.run_until(200_000)
    assert rig.controller.phase == PHASE_BOOT
    assert rig.sent == []
    for drive in rig.drives:  # now they boot: the set-up starts
        drive.next_heartbeat_us = 200_000 + drive.node_id
    rig.run_to_phase(PHASE_RUN)


# -- the way out of FAILED -------------------------------------------------------------------
def _failed_rig():
    rig = make_rig()
    drive = rig.drives[2]
    drive.od.guard = lambda index, sub, value: sdo.ABORT_VALUE_RANGE if index == 0x6060 else 0
    rig.run_until(100_000)
    assert rig.controller.phase == PHASE_FAILED
    assert_never_started(rig)
    return rig, drive


def test_an_operator_reset_in_failed_resets_the_drives_and_boots_again():
    rig, drive = _failed_rig()
    drive.od.guard = None  # the cause is gone (e.g. a drive with the right firmware)
    n_sent = len(rig.sent)
    rig.controller.request_reset()
    assert rig.controller.next_step_us() is not None  # it asks to be stepped now
    rig.run_until(rig.now_us)
    assert [f for _t, f in rig.sent[n_sent:]] == [
        nmt.command_frame(nmt.CMD_RESET_NODE, nmt.ALL_NODES)
    ]
    assert all(d.nmt_commands == [nmt.CMD_RESET_NODE] for d in rig.drives)
    n_requests = [len(d.sdo_requests) for d in rig.drives]
    rig.run_to_phase(PHASE_RUN)
    rig.run_cycles(5)
    for drive_, before in zip(rig.drives, n_requests, strict=True):  # the whole set-up again
        assert drive_.sdo_requests[before:] == expected_sdo_requests(drive_.node_id, SETUP)
        assert drive_.nmt_commands == [nmt.CMD_RESET_NODE, nmt.CMD_START]
    assert rig.controller.phase == PHASE_RUN
    assert rig.controller.supervisor.stop_code == 0


def test_a_reset_while_the_cause_persists_fails_again_and_can_be_repeated():
    rig, _drive = _failed_rig()
    for _attempt in range(2):
        rig.controller.request_reset()
        rig.run_until(rig.now_us + 100_000)
        assert rig.controller.phase == PHASE_FAILED
        assert "drive 3" in rig.controller.stop_reason
    resets = [f for _t, f in rig.sent_ids(ids.NMT)]
    assert resets == [nmt.command_frame(nmt.CMD_RESET_NODE, nmt.ALL_NODES)] * 2


def test_a_reset_after_a_drive_dropped_out_boots_every_drive_again():
    rig = running_rig()
    drive = rig.drives[1]
    t_next = rig.sync_times()[-1] + CYCLE_US
    # drive 2 lost power: boot-up, pre-operational (no TPDO1), its CiA 402 state machine reset
    rig.run_until(t_next - 900)
    drive.nmt_state = nmt.STATE_PRE_OPERATIONAL
    drive.state = cia402.SWITCH_ON_DISABLED
    rig.inject(t_next - 900, nmt.heartbeat_frame(2, nmt.STATE_BOOTUP))
    rig.run_cycles(5)
    assert rig.controller.phase == PHASE_STOPPED
    n_sent = len(rig.sent)
    rig.controller.request_reset()
    rig.run_until(rig.now_us)
    assert [f for _t, f in rig.sent[n_sent:]] == [
        nmt.command_frame(nmt.CMD_RESET_NODE, nmt.ALL_NODES)
    ]
    rig.run_to_phase(PHASE_RUN)
    rig.run_cycles(5)
    assert rig.controller.phase == PHASE_RUN
    assert rig.controller.restarts == 1
    assert len(rig.reference.starts) == 2


def test_a_reset_in_boot_or_configure_does_nothing():
    rig = make_rig()
    rig.controller.request_reset()  # BOOT
    rig.run_until(BOOT_US + 45)
    rig.controller.request_reset()  # CONFIGURE
    rig.run_to_phase(PHASE_RUN)
    assert [f for _t, f in rig.sent_ids(ids.NMT)] == [nmt.command_frame(nmt.CMD_START)]


# -- forged and unexpected frames ------------------------------------------------------------
def test_forged_sdo_aborts_never_fail_the_configuration():
    rig = make_rig()
    controller = rig.controller
    rig.run_until(BOOT_US + 45)  # every drive's first request (0x1000:0) is outstanding
    t = rig.now_us + 10
    rig.inject(t, sdo.abort_frame(ids.sdo_tx_id(3), 0x6060, 0, sdo.ABORT_GENERAL))  # not it
    rig.inject(t, sdo.abort_frame(ids.sdo_tx_id(9), 0x1000, 0, sdo.ABORT_GENERAL))  # no drive
    rig.run_until(t)
    rig.run_to_phase(PHASE_RUN)
    # after the set-up, nothing is outstanding: aborts and answers of every drive are ignored
    t = rig.sync_times()[-1] + CYCLE_US // 2
    for node in NODES:
        rig.inject(t, sdo.abort_frame(ids.sdo_tx_id(node), 0x1000, 0, sdo.ABORT_GENERAL))
    rig.run_cycles(5)
    assert controller.phase == PHASE_RUN
    ignored = controller.master.ignored_frames
    assert ignored[IGNORED_SDO_MISMATCH] == 1
    assert ignored[IGNORED_UNKNOWN_NODE] == 1
    assert ignored[IGNORED_SDO_UNEXPECTED] == 4
    assert controller.telemetry()["ignored_frames"] == 6


def test_a_second_answer_to_an_answered_request_is_ignored():
    rig = make_rig()
    rig.run_until(BOOT_US + 45)
    forged = sdo.abort_frame(ids.sdo_tx_id(1), 0x1000, 0, sdo.ABORT_GENERAL)
    rig.inject(BOOT_US + 40 + SDO_LATENCY_US, forged)  # right behind the real answer
    rig.run_to_phase(PHASE_RUN)
    assert rig.controller.master.ignored_frames[IGNORED_SDO_MISMATCH] == 1


@pytest.mark.parametrize(
    "frame, reason",
    [
        (emcy.emcy_frame(5, emcy.OVER_CURRENT, 0x03), IGNORED_UNKNOWN_NODE),
        (emcy.emcy_frame(CONTROLLER, emcy.SUP_ROD_FORCE, 0x01), IGNORED_FOREIGN_MASTER),
        (nmt.heartbeat_frame(7, nmt.STATE_BOOTUP), IGNORED_UNKNOWN_NODE),
        (nmt.heartbeat_frame(CONTROLLER, nmt.STATE_STOPPED), IGNORED_FOREIGN_MASTER),
        (pdo.pack_tpdo1(6, 0, 0, 0), IGNORED_UNKNOWN_NODE),
        (nmt.command_frame(nmt.CMD_STOP, 2), IGNORED_FOREIGN_MASTER),
        (pdo.pack_rpdo1(2, cia402.CONTROLWORD_ENABLE_OPERATION, 500), IGNORED_FOREIGN_MASTER),
        (sdo.upload_request(2, 0x6072, 0), IGNORED_FOREIGN_MASTER),
    ],
    ids=["emcy-node5", "emcy-own", "hb-node7", "hb-own", "tpdo1-node6", "nmt", "rpdo1", "sdo"],
)
def test_frames_from_unknown_nodes_or_another_master_are_ignored_and_counted(frame, reason):
    rig = running_rig()
    controller = rig.controller
    emcy_before = list(controller.master.emcy_log)
    t = rig.sync_times()[-1] + CYCLE_US // 2
    for k in range(3):
        rig.inject(t + k * CYCLE_US, frame)
    rig.run_cycles(5)
    assert controller.phase == PHASE_RUN
    assert controller.master.ignored_frames[reason] == 3
    assert controller.master.ignored_total() == 3
    assert controller.master.emcy_log == emcy_before


def test_a_drive_with_the_wrong_identity_is_refused_naming_the_object():
    # the contract's set-up checks the vendor id: expect 0xAB instead of the emulation's
    setup = tuple(
        (0x1018, 1, 0x000000AB, 0xFFFFFFFF, 4) if step[:2] == (0x1018, 1) else step
        for step in SETUP
    )
    assert setup != SETUP
    drives = [ScriptedDrive(n) for n in NODES]
    for drive in drives:
        drive.od.values[(0x1018, 1)] = 0xAB if drive.node_id != 2 else 0
    rig = rig_with(drives=drives, sdo_setup=setup)
    rig.run_until(300_000)
    assert rig.controller.phase == PHASE_FAILED
    assert rig.controller.stop_reason == (
        "drive 2 identity 0x1018:1 is 0x00000000, expected 0x000000AB"
    )
    assert_never_started(rig)


# -- time arithmetic that must hold for ever -------------------------------------------------
def test_a_heartbeat_silent_for_hours_stays_old():
    # a stamp compared directly would look fresh again after 2^32 us (71.6 min)
    master = CanopenMaster()
    meas = RodMeasurements()
    for node in NODES:
        master.on_frame(nmt.heartbeat_frame(node, nmt.STATE_BOOTUP), ticks_us(0))
    ages = []
    for t_s in range(0, 3 * 3600):  # a sample every second for three hours
        master.on_frame(nmt.heartbeat_frame(1, nmt.STATE_OPERATIONAL), ticks_us(t_s * 10**6))
        master.sync_frame()
        meas.update(master, ticks_us(t_s * 10**6 + 500))
        ages.append(meas.heartbeat_age_us[1])
    assert ages[1] == 1_000_500  # heard at 0 s, sampled at 1.0005 s
    assert all(b >= a for a, b in pairwise(ages))  # only ever older
    assert ages[-1] == INT32_MAX  # saturated, int32
    assert meas.heartbeat_age_us[0] == 500  # drive 1, heard every second, stays fresh
    assert all(-(1 << 31) <= a <= INT32_MAX for a in meas.heartbeat_age_us)


def test_a_velocity_after_a_long_gap_is_not_taken_from_a_wrapped_interval():
    master = CanopenMaster()
    meas = RodMeasurements()
    word = cia402.STATE_STATUS_BITS[cia402.OPERATION_ENABLED]

    def sample(t_us, position_inc, nodes=NODES):
        master.sync_frame()
        for node in nodes:
            master.on_frame(pdo.pack_tpdo1(node, word, position_inc, 0), ticks_us(t_us + 300))
        meas.update(master, ticks_us(t_us))

    sample(0, 1000)
    sample(2000, 1010)
    assert meas.velocity_inc_s == [5000] * 4
    # every rod but rod 1 silent for 2^32 us + 2 ms: the stamps' difference would be 2 ms
    t = 2000
    for k in range(1, 2000):
        t = 2000 + k * ((1 << 32) + 2000) // 1999
        sample(t, 1010, nodes=(1,))
    sample(t + 2000, 1020)
    assert meas.velocity_inc_s[1:] == [5000] * 3  # kept: the old sample was dropped
    assert meas.velocity_inc_s[0] == 5000
