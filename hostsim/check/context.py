"""What the rule families share while a trace streams past: the findings and the network.

`Findings` counts, per rule, how often it was applied and how often violated, and keeps
the first MAX_KEPT violations of each rule (constant memory however long the trace).
`Network` is what the trace has told so far: each drive's parameters as the controller wrote
them by SDO (defaults: protocol/objects.py), its NMT state from the commands and boot-ups,
and the timing bounds that follow (all integer microseconds).
"""

from dataclasses import dataclass

from protocol import contract, ids, nmt, objects, units

MAX_KEPT = 50  # violations kept per rule; the counts cover all of them


@dataclass(frozen=True)
class Violation:
    time_us: int  # from the trace's first frame
    rule: str
    can_id: int | None
    expected: str
    found: str

    def as_dict(self) -> dict:
        return {
            "time_s": round(self.time_us / 1e6, 6),
            "rule": self.rule,
            "can_id": self.can_id,
            "expected": self.expected,
            "found": self.found,
        }


class Findings:
    def __init__(self, rule_ids):
        self.checks = dict.fromkeys(rule_ids, 0)
        self.counts = dict.fromkeys(rule_ids, 0)
        self.kept: list[Violation] = []
        self._kept_per_rule = dict.fromkeys(rule_ids, 0)
        self.t0_us = 0

    def check(self, rule: str, n: int = 1) -> None:
        self.checks[rule] += n

    def violate(self, t_us: int, rule: str, can_id, expected: str, found: str) -> None:
        self.counts[rule] += 1
        if self._kept_per_rule[rule] < MAX_KEPT:
            self._kept_per_rule[rule] += 1
            self.kept.append(Violation(t_us - self.t0_us, rule, can_id, expected, found))

    @property
    def total(self) -> int:
        return sum(self.counts.values())


# the parameters the rules read, by (index, subindex)
CYCLE = (0x1006, 0)
HEARTBEAT = (0x1017, 0)
CONSUMER = (0x1016, 1)
SYNC_OVERFLOW = (0x1019, 0)
TPDO2_TYPE = (0x1801, 2)
ABORT_OPTION = (0x6007, 0)
QUICK_STOP_OPTION = (0x605A, 0)
MAX_TORQUE = (0x6072, 0)
QUICK_STOP_DECEL = (0x6085, 0)
_WATCHED = (
    CYCLE,
    HEARTBEAT,
    CONSUMER,
    SYNC_OVERFLOW,
    TPDO2_TYPE,
    ABORT_OPTION,
    QUICK_STOP_OPTION,
    MAX_TORQUE,
    QUICK_STOP_DECEL,
)
_DEFAULTS = {key: objects.entry(*key).default for key in _WATCHED}

# a rod at full speed (the motor's maximum, protocol/objects.py) in inc/s
_FULL_SPEED_INC_S = objects.MAX_ROD_SPEED_UM_S * units.UM_PER_INC_DEN // units.UM_PER_INC_NUM


class Drive:
    """One drive as the trace shows it."""

    def __init__(self, node_id: int):
        self.node_id = node_id
        self.params = dict(_DEFAULTS)
        self.nmt_state = None  # None until boot-up (or a command) tells
        self.booted = False

    def param(self, key):
        return self.params[key]

    def operational(self) -> bool:
        return self.nmt_state == nmt.STATE_OPERATIONAL


class Network:
    def __init__(self, node_ids, controller_id: int = ids.CONTROLLER_NODE_ID):
        self.controller_id = controller_id
        self.drives = {n: Drive(n) for n in node_ids}
        # the controller's own timing as it configured the drives (the contract makes its
        # heartbeat the drives' and its SYNC the drives' 0x1006)
        self.cycle_us = units.DEFAULT_CYCLE_US
        self.heartbeat_ms = contract.HEARTBEAT_PERIOD_MS
        self.consumer_ms = None
        self.param_listeners = []

    def written(self, t_us: int, node_id: int, key, value: int) -> None:
        """An SDO download the drive accepted."""
        drive = self.drives[node_id]
        if key in drive.params:
            drive.params[key] = value
        if key == CYCLE:
            self.cycle_us = value
        elif key == HEARTBEAT:
            self.heartbeat_ms = value
        elif key == CONSUMER and (value >> 16) & 0xFF == self.controller_id:
            self.consumer_ms = value & 0xFFFF
        for listener in self.param_listeners:
            listener(t_us, drive, key, value)

    def reaction_us(self) -> int:
        """A commanded state change shows by then: the RPDO1 is applied at the next SYNC and
        that SYNC's TPDO1 reports it (protocol: synchronous RPDO, TPDO1 deadline)."""
        return self.cycle_us + contract.TPDO1_DEADLINE_US

    def braking_us(self, drive: Drive) -> int:
        """A quick stop ramp or fault reaction from full speed at the drive's 0x6085, plus
        the drive's reaction allowance (protocol/objects.py POSITION_REACTION_US), ends by
        then, and is reported one reaction later."""
        decel = max(1, drive.param(QUICK_STOP_DECEL))
        ramp_us = _FULL_SPEED_INC_S * 1000000 // decel
        return ramp_us + objects.POSITION_REACTION_US + self.reaction_us()
