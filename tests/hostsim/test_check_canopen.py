"""A trace of python-canopen driving one emulated drive passes `exohil check`.

python-canopen (an independent CANopen master) is the controller: its SDO client runs the
contract's set-up (protocol/contract.py) and reads the PDO configuration, its NMT master
starts the drive, its SYNC producer and PDO maps carry the cycle, its BaseNode402 decodes
the statusword. Its bus is a python-can bus on virtual time (LockstepDriveBus below), so
the trace is the same on every machine however loaded: every frame either way is logged
at its virtual time, the drive answers after a fixed processing time.
"""

import queue
import threading

import can
import canopen
import numpy as np
import pytest
from repo_paths import EDS

from hostsim.canio import from_message, to_message
from hostsim.check.engine import check_trace
from hostsim.drive.node import Cia402Drive
from hostsim.plant.independent import IndependentRodPlant
from protocol import cia402, contract, ids

FRAME_US = 130  # an 8-byte frame at 1 Mbit/s, stuff bits included (about)
DRIVE_RESPONSE_US = 200  # the drive's processing time before it answers


class LockstepDriveBus(can.BusABC):
    """One drive behind a python-can bus whose clock is virtual (integer us).

    `send` (python-canopen's frames) takes FRAME_US of bus time, is logged and handed to
    the drive; what the drive answers is logged and queued for python-canopen's notifier.
    `advance_to(t)` runs the drive's timers (boot-up, heartbeats, its checks) up to t."""

    def __init__(self, drive, writer):
        super().__init__(channel="lockstep")
        self.drive = drive
        self.writer = writer
        self.now = 0
        self.rx = queue.Queue()
        self.lock = threading.Lock()
        self.periodic = []  # [next_us, period_us, frame]

    def _log(self, frame, t):
        self.writer.on_message_received(to_message(frame, t))

    def _drive_sends(self, frames, t):
        for frame in frames:
            t += FRAME_US
            self._log(frame, t)
            self.rx.put(to_message(frame, t))
        self.now = max(self.now, t)

    def send(self, msg, timeout=None):
        with self.lock:
            self.now += FRAME_US
            frame = from_message(msg)
            self._log(frame, self.now)
            if self.drive.receive(frame, self.now):
                self._drive_sends(self.drive.step(self.now), self.now + DRIVE_RESPONSE_US)

    def _recv_internal(self, timeout):
        try:
            return self.rx.get(timeout=timeout), False
        except queue.Empty:
            return None, False

    def every(self, period_us, frame):
        self.periodic.append([self.now, period_us, frame])

    def advance_to(self, t_end):
        while True:
            due = self.drive.next_step_us()
            for p in self.periodic:
                if due is None or p[0] < due:
                    due = p[0]
            if due is None or due > t_end:
                break
            self.now = max(self.now, due)
            for p in self.periodic:
                if p[0] <= self.now:
                    p[0] += p[1]
                    self.send(to_message(p[2], self.now))
            drive_due = self.drive.next_step_us()
            if drive_due is not None and drive_due <= self.now:
                with self.lock:
                    self._drive_sends(self.drive.step(self.now), self.now)
        self.now = max(self.now, t_end)


@pytest.mark.timeout(120)
def test_a_python_canopen_session_with_our_drive_passes_the_check(tmp_path):
    path = tmp_path / "canopen.log"
    writer = can.CanutilsLogWriter(str(path), channel="exohil0")
    drive = Cia402Drive(1, 0, IndependentRodPlant(), np.random.default_rng(0))
    bus = LockstepDriveBus(drive, writer)
    network = canopen.Network(bus)
    network.notifier = can.Notifier(bus, network.listeners, 0.05)
    node = canopen.BaseNode402(1, str(EDS))
    network.add_node(node)
    try:
        bus.advance_to(50000)  # power-on: the drive's boot-up
        # the controller's heartbeat (node 0x10), which the set-up makes the drive watch
        bus.every(contract.HEARTBEAT_PERIOD_MS * 1000, _frame(ids.heartbeat_id(0x10), b"\x05"))
        cycle_us = 2000
        steps = contract.sdo_setup(
            ids.CONTROLLER_NODE_ID, contract.HEARTBEAT_PERIOD_MS, cycle_us, 3000
        )
        for index, subindex, value, mask, size in steps:
            if mask:
                read = int.from_bytes(node.sdo.upload(index, subindex), "little")
                assert read & mask == value, hex(index)
            else:
                node.sdo.download(index, subindex, value.to_bytes(size, "little"))
            bus.advance_to(bus.now + 1000)
        node.setup_402_state_machine()  # python-canopen reads the PDO configuration by SDO
        received = threading.Event()
        node.tpdo[1].add_callback(lambda _map: received.set())
        node.nmt.state = "OPERATIONAL"
        t = bus.now + 1000
        for k in range(400):
            bus.advance_to(t)
            received.clear()
            # the set-up's 0x1019 makes the drive expect SYNC with its counter, 1..240
            network.sync.transmit(k % contract.SYNC_COUNTER_OVERFLOW + 1)
            assert received.wait(5.0), f"no TPDO1 after SYNC {k}"
            state = cia402.state_from_statusword(node.statusword)
            controlword = cia402.enable_controlword(state)
            if k >= 300:
                controlword = cia402.CONTROLWORD_DISABLE_VOLTAGE  # and off again
            node.rpdo[1]["Controlword"].raw = controlword
            node.rpdo[1]["Target torque"].raw = 100 if state == cia402.OPERATION_ENABLED else 0
            bus.advance_to(t + 900)
            node.rpdo[1].transmit()
            t += cycle_us
        bus.advance_to(t)
        assert node.state == "SWITCH ON DISABLED"
        assert drive.cia402_state == cia402.SWITCH_ON_DISABLED
    finally:
        network.notifier.stop()
        bus.shutdown()
        writer.stop()
    result = check_trace(str(path), node_ids=(1,)).as_dict()
    assert result["violations"] == []
    exercised = {r["rule"] for r in result["rules"] if r["checks"]}
    assert {"CTRL-SETUP", "PDO-TPDO1", "PDO-RPDO1", "402-TRANSITION", "402-DISABLE"} <= exercised
    assert result["frames"] > 1000


def _frame(can_id, data):
    from protocol.frame import Frame

    return Frame(can_id, data)
