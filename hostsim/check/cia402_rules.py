"""CiA 402 and EMCY rules: legal state changes, reaction times, EMCY codes and registers.

A drive's state is what its last TPDO1 statusword showed (protocol/cia402.py decodes it).
Between two statuswords the controller's RPDO1 controlwords are gathered as device control
commands; the next state must be reachable from the last through those commands
(cia402.TRANSITIONS) and the drive's own transitions: NOT READY TO SWITCH ON to SWITCH ON
DISABLED (1), any state to FAULT REACTION ACTIVE on a fault (13), on to FAULT (14), QUICK
STOP ACTIVE to SWITCH ON DISABLED when 0x605A is 0..4 (12), and the abort-connection
reaction 0x6007 after a communication EMCY (0x81xx, 0x82xx, 0x87xx). Reactions are pending
deadlines (context.Network.reaction_us, braking_us), settled by the state they wait for.
Times in microseconds.
"""

from hostsim.check import context as ctx
from hostsim.check.frames import emcy_code_known
from protocol import cia402, emcy

C = cia402
_FAULTY = (C.FAULT_REACTION_ACTIVE, C.FAULT)
_ABORT_REACTION = {
    C.ABORT_DISABLE_VOLTAGE: C.CMD_DISABLE_VOLTAGE,
    C.ABORT_QUICK_STOP: C.CMD_QUICK_STOP,
}
_COMMUNICATION_CLASSES = (0x81, 0x82, 0x87)


def _name(state):
    return C.STATE_NAMES.get(state, str(state))


def reachable(state, commands, quick_stop_option):
    """The states a drive in `state` may show after `commands` (a set) and its own moves."""
    ending = quick_stop_option <= C.QUICK_STOP_VOLTAGE_LIMIT_THEN_DISABLE
    found = {state}
    frontier = [state]
    while frontier:
        s = frontier.pop()
        nxt = [C.FAULT_REACTION_ACTIVE]
        if s == C.NOT_READY_TO_SWITCH_ON:
            nxt.append(C.SWITCH_ON_DISABLED)
        elif s == C.FAULT_REACTION_ACTIVE:
            nxt.append(C.FAULT)
        elif s == C.QUICK_STOP_ACTIVE and ending:
            nxt.append(C.SWITCH_ON_DISABLED)
        for command in commands:
            step = C.TRANSITIONS.get((s, command))
            if step is None:
                continue
            if step[1] == 16 and ending:
                continue  # 16 only with 0x605A = 5..8
            nxt.append(step[0])
        for n in nxt:
            if n not in found:
                found.add(n)
                frontier.append(n)
    return found


class _Pending:
    __slots__ = ("rule", "deadline", "targets", "since", "what")

    def __init__(self, rule, deadline, targets, since, what):
        self.rule = rule
        self.deadline = deadline
        self.targets = targets
        self.since = since
        self.what = what


class _Drive402:
    __slots__ = (
        "state",
        "controlword",
        "commands",
        "pending",
        "last_error_emcy",
        "last_reset_emcy",
        "fault_reset_at",
        "nonfault_at",
    )

    def __init__(self):
        self.state = None
        self.controlword = 0
        self.commands = set()
        self.pending = []  # at most one per rule
        self.last_error_emcy = None
        self.last_reset_emcy = None
        self.fault_reset_at = None
        self.nonfault_at = None


class Cia402Rules:
    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network
        self.drives = {n: _Drive402() for n in network.drives}

    # -- controller's commands ----------------------------------------------------------------
    def controlword(self, t, node_id, controlword):
        d = self.drives[node_id]
        command = C.decode_controlword(controlword, d.controlword)
        d.controlword = controlword
        if command == C.CMD_NONE:
            return
        d.commands.add(command)
        if command == C.CMD_FAULT_RESET:
            d.fault_reset_at = t
        drive = self.net.drives[node_id]
        react = t + self.net.reaction_us()
        if command == C.CMD_QUICK_STOP and d.state == C.OPERATION_ENABLED:
            targets = {C.QUICK_STOP_ACTIVE, *_FAULTY}
            if drive.param(ctx.QUICK_STOP_OPTION) == C.QUICK_STOP_DISABLE_DRIVE:
                targets.add(C.SWITCH_ON_DISABLED)
            self._expect(d, "402-QUICK-STOP", react, targets, t, "QUICK STOP ACTIVE")
        elif command == C.CMD_DISABLE_VOLTAGE and d.state in (
            C.READY_TO_SWITCH_ON,
            C.SWITCHED_ON,
            C.OPERATION_ENABLED,
            C.QUICK_STOP_ACTIVE,
        ):
            self._expect(
                d, "402-DISABLE", react, {C.SWITCH_ON_DISABLED, *_FAULTY}, t, "SWITCH ON DISABLED"
            )

    @staticmethod
    def _expect(d, rule, deadline, targets, since, what):
        for p in d.pending:
            if p.rule == rule:
                return
        d.pending.append(_Pending(rule, deadline, targets, since, what))

    # -- the drive's statusword ----------------------------------------------------------------
    def statusword(self, t, can_id, node_id, statusword):
        d = self.drives[node_id]
        self.f.check("402-STATE")
        state = C.state_from_statusword(statusword)
        if state == C.UNKNOWN:
            self.f.violate(
                t, "402-STATE", can_id, "a statusword of a CiA 402 state", f"0x{statusword:04X}"
            )
            return
        self._settle(t, can_id, node_id, d, state)
        previous = d.state
        d.state = state
        if state not in _FAULTY:
            d.nonfault_at = t
        if previous is None or previous == state:
            d.commands.clear()
            return
        drive = self.net.drives[node_id]
        option = drive.param(ctx.QUICK_STOP_OPTION)
        self.f.check("402-TRANSITION")
        if state not in reachable(previous, d.commands, option):
            self.f.violate(
                t,
                "402-TRANSITION",
                can_id,
                f"a state reachable from {_name(previous)} by the controlwords since",
                f"{_name(state)} (statusword 0x{statusword:04X})",
            )
        d.commands.clear()
        self._entered(t, node_id, d, previous, state, option)

    def _entered(self, t, node_id, d, previous, state, option):
        brake = t + self.net.braking_us(self.net.drives[node_id])
        react = t + self.net.reaction_us()
        if state == C.QUICK_STOP_ACTIVE and option <= C.QUICK_STOP_VOLTAGE_LIMIT_THEN_DISABLE:
            self._expect(
                d,
                "402-QUICK-STOP",
                brake,
                {C.SWITCH_ON_DISABLED, *_FAULTY},
                t,
                "SWITCH ON DISABLED at the end of the ramp",
            )
        if state == C.FAULT_REACTION_ACTIVE:
            self._expect(d, "402-FAULT-REACTION", brake, {C.FAULT}, t, "FAULT")
        if state in _FAULTY and previous not in _FAULTY:
            announced = d.last_error_emcy is not None and (
                d.nonfault_at is None or d.last_error_emcy >= d.nonfault_at - self.net.cycle_us
            )
            self.f.check("EMCY-FAULT")
            if not announced:
                d.pending.append(_Pending("EMCY-FAULT", react, None, t, "an EMCY of the fault"))
        if previous == C.FAULT and state not in _FAULTY:
            self.f.check("EMCY-RESET")
            since = d.fault_reset_at if d.fault_reset_at is not None else t
            if d.last_reset_emcy is None or d.last_reset_emcy < since:
                d.pending.append(_Pending("EMCY-RESET", react, None, t, "EMCY 0x0000"))

    def _settle(self, t, can_id, node_id, d, state):
        keep = []
        for p in d.pending:
            if p.targets is None:  # settled by an EMCY, not by a state
                if t > p.deadline:
                    self._late(p, p.deadline, node_id, can_id, "none")
                else:
                    keep.append(p)
                continue
            if t > p.deadline:
                found = f"{_name(state)} after {t - p.since} us"
                self._late(p, t, node_id, can_id, found)
            elif state not in p.targets:
                keep.append(p)
            else:
                self.f.check(p.rule)
        d.pending = keep

    def _late(self, p, t, node_id, can_id, found):
        self.f.check(p.rule)
        self.f.violate(
            t,
            p.rule,
            can_id,
            f"drive {node_id}: {p.what} within {p.deadline - p.since} us",
            found,
        )

    # -- EMCY ------------------------------------------------------------------------------------
    def emcy(self, t, can_id, node_id, data):
        code = data[0] | (data[1] << 8)
        register = data[2]
        self.f.check("EMCY-CODE")
        if not emcy_code_known(code):
            self.f.violate(t, "EMCY-CODE", can_id, "an error code of CiA 301", f"0x{code:04X}")
        self.f.check("EMCY-REGISTER")
        bits = emcy.ERROR_REGISTER_BITS.get(code, emcy.ERR_REG_GENERIC if code else 0)
        good = register == 0 if code == emcy.NO_ERROR else register & bits == bits
        if not good:
            self.f.violate(
                t,
                "EMCY-REGISTER",
                can_id,
                f"error register 0x{bits:02X}" + ("" if code == emcy.NO_ERROR else " set"),
                f"0x{register:02X} with code 0x{code:04X}",
            )
        d = self.drives.get(node_id)
        if d is None:
            return  # the controller's supervisor
        rule = "EMCY-RESET" if code == emcy.NO_ERROR else "EMCY-FAULT"
        if code == emcy.NO_ERROR:
            d.last_reset_emcy = t
        else:
            d.last_error_emcy = t
        # an EMCY in time settles what waited for it; a late one is reported by _settle
        d.pending = [p for p in d.pending if p.rule != rule or t > p.deadline]
        if code >> 8 in _COMMUNICATION_CLASSES:
            reaction = _ABORT_REACTION.get(self.net.drives[node_id].param(ctx.ABORT_OPTION))
            if reaction is not None:
                d.commands.add(reaction)

    def finish(self, t_end):
        for node_id, d in self.drives.items():
            for p in d.pending:
                if t_end > p.deadline:
                    self._late(p, t_end, node_id, 0x180 + node_id, "not by the end of the trace")
