"""The drive's acceptance filter (`rx_ids`, used by the lockstep runner): a classic frame
whose identifier is not in it is one receive() ignores, in every NMT state a run passes
through; and what it accepts follows the object dictionary."""

import pytest

from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import nominal
from protocol import ids
from protocol.frame import Frame


def _visible_state(drive):
    return (
        drive.next_step_us(),
        dict(drive.rejected_by_reason),
        drive.nmt_state,
        drive.device.state,
        drive.pending_rpdo,
        drive.sync_pending,
        list(drive.outbox),
        drive.consumer_last_us,
    )


@pytest.mark.parametrize("stop_us", [5_000, 60_000, 400_000])
def test_frames_outside_the_filter_are_ignored_by_receive(stop_us):
    runner = LockstepRunner(nominal(), RunConfig(duration_s=0.5))
    runner.run_until(stop_us)
    for drive in runner.drives:
        outside = [i for i in range(0x800) if i not in drive.rx_ids]
        assert ids.SYNC not in outside and ids.NMT not in outside
        before = _visible_state(drive)
        for can_id in outside:
            for data in (b"", bytes(8), b"\x05\x00"):
                assert drive.receive(Frame(can_id, data), runner.now_us) is False, hex(can_id)
        assert _visible_state(drive) == before


def test_the_filter_follows_the_object_dictionary():
    runner = LockstepRunner(nominal(), RunConfig(duration_s=0.1))
    drive = runner.drives[0]
    watched = ids.heartbeat_id(0x30)
    assert watched not in drive.rx_ids
    value = (0x30 << 16) | 100  # 0x1016:1, consume node 0x30's heartbeat within 100 ms
    drive.od.set(0x1016, 1, value)
    drive._on_od_write(0x1016, 1, value)  # what an accepted SDO write calls
    assert watched in drive.rx_ids
