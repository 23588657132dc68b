"""The paced loop: nodes stepped at their absolute deadlines, never early; frames wake it."""

import time
import uuid

import can
import pytest

from hostsim.realtime import RealtimeNodeRunner
from protocol.frame import Frame

PERIOD_US = 5000


class GridNode:
    """Due on the grid k x PERIOD_US; records (due, now) of each step; echoes 0x123."""

    name = "grid"

    def __init__(self):
        self.due = PERIOD_US
        self.steps = []
        self.pending = []

    def next_step_us(self):
        return self.due

    def receive(self, frame, now_us):
        if frame.can_id == 0x123:
            self.pending.append(Frame(0x124, frame.data))
            return True
        return False

    def step(self, now_us):
        if self.pending:  # stepped for the frame it received
            out, self.pending = self.pending, []
            return out
        self.steps.append((self.due, now_us))  # a timer step: it must not come early
        if now_us >= self.due:
            self.due += PERIOD_US  # the next grid point: a late step does not move the grid
        return []


@pytest.mark.timeout(30)
def test_steps_come_at_their_deadlines_in_order_and_frames_are_answered():
    channel = "exohil-loop-" + uuid.uuid4().hex
    node = GridNode()
    with (
        can.Bus(interface="virtual", channel=channel) as bus,
        can.Bus(interface="virtual", channel=channel) as peer,
    ):
        runner = RealtimeNodeRunner(bus, [node])
        with runner:
            time.sleep(0.3)
            peer.send(can.Message(arbitration_id=0x123, data=b"\x2a", is_extended_id=False))
            answer = peer.recv(5.0)
            time.sleep(0.05)
        assert answer is not None and answer.arbitration_id == 0x124
        assert bytes(answer.data) == b"\x2a"
    dues = [due for due, _now in node.steps]
    assert len(dues) >= 10
    assert dues == [PERIOD_US * (k + 1) for k in range(len(dues))]  # none skipped
    assert all(now >= due for due, now in node.steps)  # never early
    stats = runner.loop.stats.summary()
    assert stats["frames_received"] == 1 and stats["frames_sent"] == 1
