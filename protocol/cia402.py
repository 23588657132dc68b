"""CiA 402 device control: states, controlword commands, statusword bits, transition table.

Shared by the emulated drives (which run the state machine) and the firmware master
(which reads statuswords and issues controlwords). States are small integers so the
firmware can use them on MicroPython. Transition numbers follow CiA 402-2 (figure
"state machine"), 0..16.
"""

# States
NOT_READY_TO_SWITCH_ON = 0
SWITCH_ON_DISABLED = 1
READY_TO_SWITCH_ON = 2
SWITCHED_ON = 3
OPERATION_ENABLED = 4
QUICK_STOP_ACTIVE = 5
FAULT_REACTION_ACTIVE = 6
FAULT = 7
UNKNOWN = -1

STATE_NAMES = {
    NOT_READY_TO_SWITCH_ON: "NOT READY TO SWITCH ON",
    SWITCH_ON_DISABLED: "SWITCH ON DISABLED",
    READY_TO_SWITCH_ON: "READY TO SWITCH ON",
    SWITCHED_ON: "SWITCHED ON",
    OPERATION_ENABLED: "OPERATION ENABLED",
    QUICK_STOP_ACTIVE: "QUICK STOP ACTIVE",
    FAULT_REACTION_ACTIVE: "FAULT REACTION ACTIVE",
    FAULT: "FAULT",
    UNKNOWN: "UNKNOWN",
}

# Statusword (0x6041) bits
SW_READY_TO_SWITCH_ON = 0x0001
SW_SWITCHED_ON = 0x0002
SW_OPERATION_ENABLED = 0x0004
SW_FAULT = 0x0008
SW_VOLTAGE_ENABLED = 0x0010
SW_QUICK_STOP = 0x0020  # active low: 0 while a quick stop is in progress
SW_SWITCH_ON_DISABLED = 0x0040
SW_WARNING = 0x0080
SW_REMOTE = 0x0200
SW_TARGET_REACHED = 0x0400
SW_INTERNAL_LIMIT = 0x0800
SW_FOLLOWING_COMMAND = 0x1000  # CSP/CSV/CST: drive follows the command value
# manufacturer-specific bits 14-15 in TPDO1: the low two bits of the SYNC counter (0x1019)
# of the SYNC the sample belongs to (protocol/contract.py SYNC_COUNTER_OVERFLOW says why)
SW_SYNC_ECHO_SHIFT = 14
SW_SYNC_ECHO_MASK = 0xC000

# (mask, value, state), checked in order
_STATUS_PATTERNS = (
    (0x004F, 0x0000, NOT_READY_TO_SWITCH_ON),
    (0x004F, 0x0040, SWITCH_ON_DISABLED),
    (0x006F, 0x0021, READY_TO_SWITCH_ON),
    (0x006F, 0x0023, SWITCHED_ON),
    (0x006F, 0x0027, OPERATION_ENABLED),
    (0x006F, 0x0007, QUICK_STOP_ACTIVE),
    (0x004F, 0x000F, FAULT_REACTION_ACTIVE),
    (0x004F, 0x0008, FAULT),
)

# The state bits each state shows (bits 0-3, 5, 6)
STATE_STATUS_BITS = {
    NOT_READY_TO_SWITCH_ON: 0x0000,
    SWITCH_ON_DISABLED: 0x0040,
    READY_TO_SWITCH_ON: 0x0021,
    SWITCHED_ON: 0x0023,
    OPERATION_ENABLED: 0x0027,
    QUICK_STOP_ACTIVE: 0x0007,
    FAULT_REACTION_ACTIVE: 0x000F,
    FAULT: 0x0008,
}

# Controlword (0x6040) bits
CW_SWITCH_ON = 0x0001
CW_ENABLE_VOLTAGE = 0x0002
CW_QUICK_STOP = 0x0004  # active low
CW_ENABLE_OPERATION = 0x0008
CW_FAULT_RESET = 0x0080
CW_HALT = 0x0100

# Controlword values a master sends for each command
CONTROLWORD_SHUTDOWN = 0x0006
CONTROLWORD_SWITCH_ON = 0x0007
CONTROLWORD_DISABLE_OPERATION = 0x0007
CONTROLWORD_ENABLE_OPERATION = 0x000F
CONTROLWORD_DISABLE_VOLTAGE = 0x0000
CONTROLWORD_QUICK_STOP = 0x0002
CONTROLWORD_FAULT_RESET = 0x0080

# Device control commands decoded from a controlword
CMD_NONE = 0
CMD_SHUTDOWN = 1
CMD_SWITCH_ON = 2
CMD_SWITCH_ON_ENABLE = 3  # "switch on + enable operation": 0x0F seen in READY TO SWITCH ON
CMD_DISABLE_VOLTAGE = 4
CMD_QUICK_STOP = 5
CMD_DISABLE_OPERATION = 6
CMD_ENABLE_OPERATION = 7
CMD_FAULT_RESET = 8


def state_from_statusword(statusword):
    for mask, value, state in _STATUS_PATTERNS:
        if statusword & mask == value:
            return state
    return UNKNOWN


def decode_controlword(controlword, previous_controlword):
    """Device control command in a controlword (CiA 402-2 table "command coding").

    Fault reset acts on the rising edge of bit 7, so the previous controlword is needed.
    """
    if controlword & CW_FAULT_RESET and not previous_controlword & CW_FAULT_RESET:
        return CMD_FAULT_RESET
    if controlword & CW_FAULT_RESET:
        return CMD_NONE  # bit 7 held high: the other bits are ignored until it falls
    if not controlword & CW_ENABLE_VOLTAGE:
        return CMD_DISABLE_VOLTAGE
    if not controlword & CW_QUICK_STOP:
        return CMD_QUICK_STOP
    if not controlword & CW_SWITCH_ON:
        return CMD_SHUTDOWN
    if controlword & CW_ENABLE_OPERATION:
        return CMD_ENABLE_OPERATION
    return CMD_SWITCH_ON


# (state, command) -> (next state, transition number). CMD_SWITCH_ON doubles as
# "disable operation" (same bits: 0x07) and CMD_ENABLE_OPERATION as "switch on + enable"
# (0x0F), which is how CiA 402 codes them. Quick-stop completion (12) and fault
# handling (13, 14) are not commands: the drive applies them itself.
TRANSITIONS = {
    (SWITCH_ON_DISABLED, CMD_SHUTDOWN): (READY_TO_SWITCH_ON, 2),
    (READY_TO_SWITCH_ON, CMD_SWITCH_ON): (SWITCHED_ON, 3),
    (READY_TO_SWITCH_ON, CMD_ENABLE_OPERATION): (OPERATION_ENABLED, 3),  # 3 then 4
    (SWITCHED_ON, CMD_ENABLE_OPERATION): (OPERATION_ENABLED, 4),
    (OPERATION_ENABLED, CMD_SWITCH_ON): (SWITCHED_ON, 5),
    (SWITCHED_ON, CMD_SHUTDOWN): (READY_TO_SWITCH_ON, 6),
    (READY_TO_SWITCH_ON, CMD_DISABLE_VOLTAGE): (SWITCH_ON_DISABLED, 7),
    (READY_TO_SWITCH_ON, CMD_QUICK_STOP): (SWITCH_ON_DISABLED, 7),
    (OPERATION_ENABLED, CMD_SHUTDOWN): (READY_TO_SWITCH_ON, 8),
    (OPERATION_ENABLED, CMD_DISABLE_VOLTAGE): (SWITCH_ON_DISABLED, 9),
    (SWITCHED_ON, CMD_DISABLE_VOLTAGE): (SWITCH_ON_DISABLED, 10),
    (SWITCHED_ON, CMD_QUICK_STOP): (SWITCH_ON_DISABLED, 10),
    (OPERATION_ENABLED, CMD_QUICK_STOP): (QUICK_STOP_ACTIVE, 11),
    (QUICK_STOP_ACTIVE, CMD_DISABLE_VOLTAGE): (SWITCH_ON_DISABLED, 12),
    (FAULT, CMD_FAULT_RESET): (SWITCH_ON_DISABLED, 15),
    (QUICK_STOP_ACTIVE, CMD_ENABLE_OPERATION): (OPERATION_ENABLED, 16),  # only if 0x605A is 5..8
}

# Quick stop option code 0x605A
QUICK_STOP_DISABLE_DRIVE = 0  # torque off at once, coast
QUICK_STOP_SLOW_DOWN_THEN_DISABLE = 1
QUICK_STOP_RAMP_THEN_DISABLE = 2
QUICK_STOP_CURRENT_LIMIT_THEN_DISABLE = 3
QUICK_STOP_VOLTAGE_LIMIT_THEN_DISABLE = 4
QUICK_STOP_SLOW_DOWN_STAY = 5
QUICK_STOP_RAMP_STAY = 6
QUICK_STOP_CURRENT_LIMIT_STAY = 7
QUICK_STOP_VOLTAGE_LIMIT_STAY = 8

# Fault reaction option code 0x605E
FAULT_REACTION_DISABLE_DRIVE = 0
FAULT_REACTION_SLOW_DOWN = 1
FAULT_REACTION_QUICK_STOP_RAMP = 2

# Abort connection option code 0x6007 (reaction to RPDO/SYNC/heartbeat loss)
ABORT_NO_ACTION = 0
ABORT_FAULT = 1
ABORT_DISABLE_VOLTAGE = 2
ABORT_QUICK_STOP = 3

# Modes of operation 0x6060
MODE_CYCLIC_SYNC_POSITION = 8
MODE_CYCLIC_SYNC_VELOCITY = 9
MODE_CYCLIC_SYNC_TORQUE = 10


# What a master sends a drive, from the drive's state in its last statusword. Plain
# functions of the state so that the firmware master and the protocol document share them.
def enable_controlword(state):
    """The controlword that moves a drive in `state` one step towards OPERATION ENABLED.

    SWITCH ON DISABLED -> shutdown; READY TO SWITCH ON, SWITCHED ON -> enable operation
    (CiA 402 takes 0x0F there as switch on + enable); OPERATION ENABLED -> enable operation
    (stay); any other state (FAULT included: a reset is an explicit decision, see
    `reset_controlword`) -> disable voltage.
    """
    if state == SWITCH_ON_DISABLED:
        return CONTROLWORD_SHUTDOWN
    if state in (READY_TO_SWITCH_ON, SWITCHED_ON, OPERATION_ENABLED):
        return CONTROLWORD_ENABLE_OPERATION
    return CONTROLWORD_DISABLE_VOLTAGE


def reset_controlword(state):
    """Fault reset (bit 7; acts on its rising edge) for a drive in FAULT, disable voltage for
    any other, so that every drive restarts its enable sequence from SWITCH ON DISABLED."""
    if state == FAULT:
        return CONTROLWORD_FAULT_RESET
    return CONTROLWORD_DISABLE_VOLTAGE
