"""Stateful property test of an emulated drive: random controlwords, torques, faults, NMT
commands and SYNCs; the CiA 402 invariants hold after every step, and the statusword the
drive puts on the wire (TPDO1) tells the state it was in when it latched its feedback."""

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from hostsim.drive.node import Cia402Drive, power_stage
from hostsim.plant.independent import IndependentRodPlant
from protocol import cia402 as S
from protocol import emcy, ids, nmt, pdo
from protocol.frame import Frame

# every state change a drive may make on its own or on command (CiA 402 figure)
ALLOWED = {(a, b) for (a, _cmd), (b, _n) in S.TRANSITIONS.items()} | {
    (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE),  # 11, also on a communication error
    (S.OPERATION_ENABLED, S.SWITCH_ON_DISABLED),  # 9, or a quick stop with option 0
    (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED),  # 12, quick stop completed
    (S.FAULT_REACTION_ACTIVE, S.FAULT),  # 14
    (S.SWITCHED_ON, S.SWITCH_ON_DISABLED),
}
ALLOWED |= {(s, S.FAULT_REACTION_ACTIVE) for s in range(8)} | {(s, S.FAULT) for s in range(8)}

CONTROLWORDS = st.one_of(
    st.sampled_from([0x00, 0x02, 0x06, 0x07, 0x0F, 0x80, 0x10F]), st.integers(0, 0xFFFF)
)
FAULTS = st.sampled_from([emcy.ENCODER_FAULT, emcy.OVER_CURRENT, emcy.GENERIC])


class DriveMachine(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.plant = IndependentRodPlant()
        self.drive = Cia402Drive(1, 0, self.plant, np.random.default_rng(0))
        self.t = self.drive.config.boot_time_us
        self.drive.step(self.t)
        self.drive.receive(nmt.command_frame(nmt.CMD_START), self.t)
        self.state = self.drive.cia402_state
        self.last_tpdo1 = None
        self.wire = []  # (state told by each TPDO1 of the last step, drive's latch record, now)

    def _step(self, now_us):
        self.wire = []
        for frame in self.drive.step(now_us):
            if frame.can_id == ids.tpdo1_id(1):
                self.last_tpdo1 = pdo.unpack_tpdo1(frame)
                told = S.state_from_statusword(self.last_tpdo1[0])
                self.wire.append((told, self.drive.telemetry()["latched"], now_us))
        new = self.drive.cia402_state
        assert new == self.state or (self.state, new) in ALLOWED, (self.state, new)
        self.state = new

    @rule(controlword=CONTROLWORDS, torque=st.integers(-3000, 3000))
    def rpdo_then_sync(self, controlword, torque):
        self.drive.receive(pdo.pack_rpdo1(1, controlword, torque), self.t + 500)
        self.t += 2000
        self.drive.receive(Frame(ids.SYNC), self.t)
        self._step(self.t)

    @rule(cycles=st.integers(1, 10))
    def sync_only(self, cycles):
        for _ in range(cycles):
            self.t += 2000
            self.drive.receive(Frame(ids.SYNC), self.t)
            self._step(self.t)

    @rule(ms=st.integers(1, 30))
    def silence(self, ms):
        """No frame for a while: the drive's own timers run (limit checks, deadlines)."""
        end = self.t + ms * 1000
        while True:
            due = self.drive.next_step_us()
            if due is None or due > end:
                break
            self.t = max(self.t, due)
            self._step(self.t)
        self.t = end

    @rule(code=FAULTS)
    def inject(self, code):
        self.drive.inject_fault(code, self.t)
        self._step(self.t)

    @rule(code=FAULTS)
    def clear(self, code):
        self.drive.clear_fault(code)

    @rule(command=st.sampled_from([nmt.CMD_START, nmt.CMD_STOP, nmt.CMD_ENTER_PRE_OPERATIONAL]))
    def nmt_command(self, command):
        self.drive.receive(nmt.command_frame(command), self.t)
        self._step(self.t)

    @invariant()
    def torque_only_when_enabled(self):
        mode = self.drive.stage.mode
        state = self.drive.cia402_state
        if mode == power_stage.TORQUE:
            assert state == S.OPERATION_ENABLED
        if mode == power_stage.BRAKE:
            assert state in (S.QUICK_STOP_ACTIVE, S.FAULT_REACTION_ACTIVE, S.OPERATION_ENABLED)
        if state in (S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.FAULT):
            assert mode == power_stage.OFF

    @invariant()
    def statusword_tells_the_state(self):
        if self.last_tpdo1 is not None:
            decoded = S.state_from_statusword(self.last_tpdo1[0])
            assert decoded in range(8)

    @invariant()
    def wire_statusword_is_the_latched_state(self):
        for told, latched, now_us in self.wire:
            assert latched["time_us"] == now_us
            assert told == latched["state"], (told, latched)
            # nothing these rules do moves the state after the latch within the step (no
            # heartbeat consumer runs, a SYNC deadline lies after its SYNC), so the state
            # on the wire is also the drive's state now: the latch record is not trusted alone
            assert told == self.drive.cia402_state, (told, self.drive.cia402_state)

    @invariant()
    def a_fault_has_a_code(self):
        if self.drive.cia402_state in (S.FAULT, S.FAULT_REACTION_ACTIVE):
            assert self.drive.device.error_code != emcy.NO_ERROR

    @invariant()
    def fault_leaves_only_by_reset_without_cause(self):
        if self.drive.device.persisting:
            assert self.drive.cia402_state in (S.FAULT, S.FAULT_REACTION_ACTIVE)


DriveMachine.TestCase.settings = settings(max_examples=60, stateful_step_count=40, deadline=None)
test_drive_state_machine = DriveMachine.TestCase
