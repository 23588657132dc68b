"""The CANopen master on its own: SYNC counter, configuration checks, enable controlwords.

Golden frames and tables through the master's public methods (sync_frame, on_frame,
enable_controlword, reset_controlword, check_sdo_setup); the exchanges with drives are
in tests/firmware/test_controller_scripted.py. Times in integer microseconds.
"""

import pytest

from firmware.canopen_master import CanopenMaster, check_sdo_setup
from protocol import cia402, contract, ids, nmt, pdo
from protocol.frame import Frame

SETUP = contract.sdo_setup(ids.CONTROLLER_NODE_ID, 100, 2000, 3000)


@pytest.mark.parametrize("overflow", [2, 3, 17, 240])
def test_sync_counter_counts_1_to_overflow_and_wraps(overflow):
    master = CanopenMaster(sync_counter_overflow=overflow)
    frames = [master.sync_frame() for _ in range(2 * overflow + 3)]
    assert all(f.can_id == ids.SYNC and len(f.data) == 1 for f in frames)
    counters = [f.data[0] for f in frames]
    expected = [1 + i % overflow for i in range(2 * overflow + 3)]
    assert counters == expected
    assert master.cycle == len(frames) - 1


def test_a_tpdo1_echoing_an_older_sync_counter_is_late_not_fresh():
    master = CanopenMaster(sync_counter_overflow=contract.SYNC_COUNTER_OVERFLOW)
    word = cia402.STATE_STATUS_BITS[cia402.OPERATION_ENABLED]
    counters = [master.sync_frame().data[0] for _ in range(3)]  # 1, 2, 3: now at SYNC 3
    assert counters == [1, 2, 3]
    for echoed, fresh in ((1, False), (2, False), (3, True)):
        sw = word | (echoed & 3) << cia402.SW_SYNC_ECHO_SHIFT
        rod = master.on_frame(pdo.pack_tpdo1(1, sw, 1000 + echoed, 0), 0)
        assert (rod == 0) == fresh and (master.drives[0].tpdo1_cycle == master.cycle) == fresh
    assert master.late_tpdo1 == 2
    assert master.drives[0].position_inc == 1003  # only the fresh one was taken
    assert master.drives[0].state == cia402.OPERATION_ENABLED  # bits 14-15 are not state
    # across the wrap (240 -> 1) the two bits count on: 240 & 3 == 0, then 1
    for _ in range(contract.SYNC_COUNTER_OVERFLOW - 3 + 1):
        master.sync_frame()
    assert master.sync_counter == 1
    sw = word | 1 << cia402.SW_SYNC_ECHO_SHIFT
    assert master.on_frame(pdo.pack_tpdo1(1, sw, 0, 0), 0) == 0


def test_sync_without_counter_is_empty():
    master = CanopenMaster()
    assert [master.sync_frame() for _ in range(3)] == [Frame(ids.SYNC, b"")] * 3


@pytest.mark.parametrize("overflow", [1, 241, 255, -1])
def test_sync_counter_overflow_outside_cia301_range_is_refused(overflow):
    with pytest.raises(ValueError):
        CanopenMaster(sync_counter_overflow=overflow)


def test_contract_setup_fits():
    check_sdo_setup(SETUP)
    CanopenMaster(sdo_setup=SETUP)


@pytest.mark.parametrize(
    "step",
    [
        (0x6060, 0, 256, 0, 1),  # 9 bits in 1 byte
        (0x1017, 0, 0x10000, 0, 2),
        (0x1016, 1, 1 << 32, 0, 4),
        (0x6072, 0, -1, 0, 2),  # signed values go in two's complement
        (0x6072, 0, 1, 0, 0),
        (0x6072, 0, 1, 0, 5),
        (0x6502, 0, 0x200, -1, 4),
    ],
)
def test_setup_value_that_does_not_fit_is_refused(step):
    with pytest.raises(ValueError):
        check_sdo_setup((*SETUP, step))
    with pytest.raises(ValueError):
        CanopenMaster(sdo_setup=(step,))


@pytest.mark.parametrize("step", [(0x6060, 0, 255, 0, 1), (0x1016, 1, 0xFFFFFFFF, 0, 4)])
def test_setup_value_at_the_edge_of_its_size_fits(step):
    check_sdo_setup((step,))


@pytest.mark.parametrize(
    "state, controlword",
    [
        (cia402.SWITCH_ON_DISABLED, cia402.CONTROLWORD_SHUTDOWN),
        (cia402.READY_TO_SWITCH_ON, cia402.CONTROLWORD_ENABLE_OPERATION),
        (cia402.SWITCHED_ON, cia402.CONTROLWORD_ENABLE_OPERATION),
        (cia402.OPERATION_ENABLED, cia402.CONTROLWORD_ENABLE_OPERATION),
        (cia402.NOT_READY_TO_SWITCH_ON, cia402.CONTROLWORD_DISABLE_VOLTAGE),
        (cia402.QUICK_STOP_ACTIVE, cia402.CONTROLWORD_DISABLE_VOLTAGE),
        (cia402.FAULT_REACTION_ACTIVE, cia402.CONTROLWORD_DISABLE_VOLTAGE),
        (cia402.FAULT, cia402.CONTROLWORD_DISABLE_VOLTAGE),  # no reset without a request
    ],
)
def test_enable_controlword_follows_the_statusword(state, controlword):
    master = CanopenMaster()
    master.sync_frame()
    word = cia402.STATE_STATUS_BITS[state] | cia402.SW_REMOTE
    assert master.on_frame(pdo.pack_tpdo1(3, word, 1234, -5), 100) == 2
    assert master.drives[2].state == state
    assert master.enable_controlword(2) == controlword
    expected_reset = (
        cia402.CONTROLWORD_FAULT_RESET
        if state == cia402.FAULT
        else cia402.CONTROLWORD_DISABLE_VOLTAGE
    )
    assert master.reset_controlword(2) == expected_reset


def test_tpdo1_belongs_to_the_cycle_it_came_in():
    master = CanopenMaster()
    master.sync_frame()
    word = cia402.STATE_STATUS_BITS[cia402.OPERATION_ENABLED]
    for node in (1, 2, 3):
        master.on_frame(pdo.pack_tpdo1(node, word, 10 * node, 0), 300)
    assert not master.all_tpdo1_in()
    master.on_frame(pdo.pack_tpdo1(4, word, 40, 0), 400)
    assert master.all_tpdo1_in() and master.all_enabled()
    assert [d.position_inc for d in master.drives] == [10, 20, 30, 40]
    master.sync_frame()  # a new cycle: last cycle's samples are no longer fresh
    assert not master.all_tpdo1_in()
    assert master.on_frame(Frame(ids.tpdo1_id(4), bytes(7)), 500) == -1
    assert master.rejected_frames == 1
    assert not master.all_tpdo1_in()


def test_only_a_boot_up_counts_as_booted():
    master = CanopenMaster()
    for node in (1, 2, 3, 4):
        master.on_frame(nmt.heartbeat_frame(node, nmt.STATE_OPERATIONAL), 10)
        master.on_frame(nmt.heartbeat_frame(node, nmt.STATE_PRE_OPERATIONAL), 10)
        master.on_frame(nmt.heartbeat_frame(node, nmt.STATE_STOPPED), 10)
    master.on_frame(Frame(ids.heartbeat_id(4), b""), 10)  # malformed: not a boot-up
    assert not master.all_booted()
    assert master.rejected_frames == 1
    for node in (1, 2, 3):
        master.on_frame(nmt.heartbeat_frame(node, nmt.STATE_BOOTUP), 20)
    assert not master.all_booted()
    master.on_frame(nmt.heartbeat_frame(4, nmt.STATE_BOOTUP), 30)
    assert master.all_booted()
    assert master.start_frame() == Frame(ids.NMT, bytes((nmt.CMD_START, 0)))
