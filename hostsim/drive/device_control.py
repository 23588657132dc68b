"""CiA 402 device control of an emulated drive: state machine, quick stop, faults, reset.

Independent of CAN: the drive node (hostsim/drive/node.py) feeds it controlwords, faults and
communication errors, and reads back the state, the statusword bits and the EMCY codes
to announce. The power stage follows the state: OPERATION ENABLED takes the torque
target, QUICK STOP ACTIVE and FAULT REACTION ACTIVE brake with the inner speed loop, every
other state leaves the bridge off.

Faults latch: the drive stays in FAULT until a fault reset (rising edge of controlword
bit 7) arrives while the cause is gone; a reset while the cause persists is refused (the
drive stays in FAULT and says so again by EMCY). Communication errors handled by the abort
connection option 0x6007 are not faults unless the option says so (1).

Option codes (read from the object dictionary at the moment they apply):
0x605A quick stop: 0 disable drive, 1-4 brake then SWITCH ON DISABLED, 5-8 brake and stay;
0x605E fault reaction: 0 torque off at once, 1-2 brake, then FAULT. The spec accepts only
0, 2, 6 and 0, 2 (protocol/objects.py): braking is always along 0x6085.
Some faults never brake (no trustworthy speed or no power): IMMEDIATE_OFF_CODES.
"""

from protocol import cia402, emcy

IMMEDIATE_OFF_CODES = (
    emcy.ENCODER_FAULT,
    emcy.DC_LINK_OVER_VOLTAGE,
    emcy.DC_LINK_UNDER_VOLTAGE,
)


class DeviceControl:
    def __init__(self, od):
        self.od = od
        self.reset()

    def reset(self) -> None:
        self.state = cia402.NOT_READY_TO_SWITCH_ON
        self.controlword = 0
        self.fault_code = emcy.NO_ERROR  # the fault that took the drive to FAULT
        self.persisting: set[int] = set()  # fault causes still present
        self.warning_code = emcy.NO_ERROR  # communication error handled without a fault
        self.pending_emcy: list[int] = []  # codes to announce, in order

    # -- inputs ----------------------------------------------------------------------
    def self_test_done(self) -> None:
        if self.state == cia402.NOT_READY_TO_SWITCH_ON:
            self.state = cia402.SWITCH_ON_DISABLED  # transition 1

    def apply_controlword(self, controlword: int) -> None:
        command = cia402.decode_controlword(controlword, self.controlword)
        self.controlword = controlword
        if command == cia402.CMD_NONE:
            return
        state = self.state
        if state == cia402.FAULT and command == cia402.CMD_FAULT_RESET:
            self._fault_reset()
            return
        if state == cia402.OPERATION_ENABLED and command == cia402.CMD_QUICK_STOP:
            self._quick_stop()
            return
        if state == cia402.QUICK_STOP_ACTIVE and command == cia402.CMD_ENABLE_OPERATION:
            if 5 <= self.od.get(0x605A) <= 8:
                self.state = cia402.OPERATION_ENABLED  # transition 16
            return
        nxt = cia402.TRANSITIONS.get((state, command))
        if nxt is None:
            return
        self.state = nxt[0]
        if nxt[1] == 2 and self.warning_code != emcy.NO_ERROR:
            # re-enabling after a handled communication error: announce it is over
            self.warning_code = emcy.NO_ERROR
            self.pending_emcy.append(emcy.NO_ERROR)

    def fault(self, code: int, persists: bool = False) -> None:
        """A fault occurred (transition 13). persists: the cause stays until cleared."""
        if persists:
            self.persisting.add(code)
        if self.state in (cia402.FAULT, cia402.FAULT_REACTION_ACTIVE):
            return
        self.fault_code = code
        self.pending_emcy.append(code)
        if code in IMMEDIATE_OFF_CODES or self.od.get(0x605E) == 0:
            self.state = cia402.FAULT
        else:
            self.state = cia402.FAULT_REACTION_ACTIVE

    def clear_cause(self, code: int) -> None:
        self.persisting.discard(code)

    def communication_error(self, code: int) -> None:
        """RPDO deadline, heartbeat or SYNC loss: EMCY, then the abort connection option."""
        option = self.od.get(0x6007)
        if option == cia402.ABORT_FAULT:
            self.fault(code)
            return
        self.warning_code = code
        self.pending_emcy.append(code)
        if self.state != cia402.OPERATION_ENABLED:
            return
        if option == cia402.ABORT_QUICK_STOP:
            self._quick_stop()
        elif option == cia402.ABORT_DISABLE_VOLTAGE:
            self.state = cia402.SWITCH_ON_DISABLED

    def at_standstill(self) -> None:
        """The motor has stopped: braking states complete (transitions 12 and 14)."""
        if self.state == cia402.QUICK_STOP_ACTIVE and 1 <= self.od.get(0x605A) <= 4:
            self.state = cia402.SWITCH_ON_DISABLED
        elif self.state == cia402.FAULT_REACTION_ACTIVE:
            self.state = cia402.FAULT

    # -- internals ---------------------------------------------------------------------
    def _quick_stop(self) -> None:
        if self.od.get(0x605A) == cia402.QUICK_STOP_DISABLE_DRIVE:
            self.state = cia402.SWITCH_ON_DISABLED
        else:
            self.state = cia402.QUICK_STOP_ACTIVE

    def _fault_reset(self) -> None:
        if self.persisting:
            self.pending_emcy.append(self.fault_code)  # refused: the cause is still there
            return
        self.state = cia402.SWITCH_ON_DISABLED  # transition 15
        self.fault_code = emcy.NO_ERROR
        self.warning_code = emcy.NO_ERROR
        self.pending_emcy.append(emcy.NO_ERROR)

    # -- outputs -----------------------------------------------------------------------
    @property
    def braking(self) -> bool:
        return self.state in (cia402.QUICK_STOP_ACTIVE, cia402.FAULT_REACTION_ACTIVE)

    @property
    def error_code(self) -> int:
        if self.fault_code != emcy.NO_ERROR:
            return self.fault_code
        return self.warning_code

    def error_register(self) -> int:
        code = self.error_code
        if code == emcy.NO_ERROR:
            return 0
        return emcy.ERROR_REGISTER_BITS.get(code, emcy.ERR_REG_GENERIC)

    def statusword(self, limited: bool) -> int:
        state = self.state
        word = cia402.STATE_STATUS_BITS.get(state, 0) | cia402.SW_REMOTE
        if state in (
            cia402.READY_TO_SWITCH_ON,
            cia402.SWITCHED_ON,
            cia402.OPERATION_ENABLED,
            cia402.QUICK_STOP_ACTIVE,
            cia402.FAULT_REACTION_ACTIVE,
        ):
            word |= cia402.SW_VOLTAGE_ENABLED
        if state == cia402.OPERATION_ENABLED:
            word |= cia402.SW_FOLLOWING_COMMAND
            if limited:
                word |= cia402.SW_INTERNAL_LIMIT
        if self.warning_code != emcy.NO_ERROR and state != cia402.FAULT:
            word |= cia402.SW_WARNING
        return word

    def take_emcy(self) -> list[int]:
        out = self.pending_emcy
        self.pending_emcy = []
        return out
