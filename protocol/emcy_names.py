"""Host-only: the EMCY code table (name, source, error register bits, reaction) for tools.

Generators (DBC, protocol document), reports and tests read names from here; the firmware
imports only protocol/emcy.py (codes, register bits, pack/parse), so these strings never
reach the MCU's heap. Every code of protocol/emcy.py has a row, with the same bits.
"""

from protocol.emcy import (
    CAN_OVERRUN,
    COMMUNICATION,
    DC_LINK_OVER_VOLTAGE,
    DC_LINK_UNDER_VOLTAGE,
    ENCODER_FAULT,
    ERR_REG_COMMUNICATION,
    ERR_REG_CURRENT,
    ERR_REG_DEVICE_PROFILE,
    ERR_REG_GENERIC,
    ERR_REG_MANUFACTURER,
    ERR_REG_VOLTAGE,
    ERROR_REGISTER_BITS,
    GENERIC,
    HEARTBEAT_ERROR,
    NO_ERROR,
    OVER_CURRENT,
    PDO_LENGTH_ERROR,
    POSITION_LIMIT,
    ROD_FORCE_LIMIT,
    RPDO_TIMEOUT,
    SOURCE_CONTROLLER,
    SOURCE_DRIVE,
    SUP_DRIVE_FAULT,
    SUP_FORCE_FIGHT,
    SUP_FROZEN_ENCODER,
    SUP_LOAD_CELL_MISMATCH,
    SUP_LOST_COMMUNICATION,
    SUP_OVER_STROKE,
    SUP_RANGE_OF_MOTION,
    SUP_ROD_FORCE,
    SUP_ROD_SPEED,
    SUP_SENSOR_FAULT,
    SUP_STEP_OVERRUN,
    SUP_STUCK_LOAD_CELL,
    SUP_TORQUE_IMPLAUSIBLE,
    SYNC_ERROR,
)

_G = ERR_REG_GENERIC
_COMM = ERR_REG_GENERIC | ERR_REG_COMMUNICATION
_MAN = ERR_REG_GENERIC | ERR_REG_MANUFACTURER


# (code, name, source, error register bits, reaction)
CODES = (
    (NO_ERROR, "error reset / no error", SOURCE_DRIVE, 0, "none: all errors cleared"),
    (GENERIC, "generic error", SOURCE_DRIVE, _G, "fault reaction (0x605E), then FAULT"),
    (
        OVER_CURRENT,
        "continuous over-current",
        SOURCE_DRIVE,
        _G | ERR_REG_CURRENT,
        "fault reaction (0x605E), then FAULT",
    ),
    (
        DC_LINK_OVER_VOLTAGE,
        "DC link over-voltage",
        SOURCE_DRIVE,
        _G | ERR_REG_VOLTAGE,
        "torque off at once, FAULT",
    ),
    (
        DC_LINK_UNDER_VOLTAGE,
        "DC link under-voltage",
        SOURCE_DRIVE,
        _G | ERR_REG_VOLTAGE,
        "torque off at once, FAULT",
    ),
    (
        ENCODER_FAULT,
        "incremental sensor 1 fault",
        SOURCE_DRIVE,
        _G | ERR_REG_DEVICE_PROFILE,
        "torque off at once (no speed to brake on), FAULT",
    ),
    (
        COMMUNICATION,
        "communication: NMT OPERATIONAL left while enabled",
        SOURCE_DRIVE,
        _COMM,
        "abort connection option (0x6007)",
    ),
    (CAN_OVERRUN, "CAN overrun (objects lost)", SOURCE_DRIVE, _COMM, "warning only"),
    (
        HEARTBEAT_ERROR,
        "heartbeat consumer timeout (controller lost)",
        SOURCE_DRIVE,
        _COMM,
        "abort connection option (0x6007)",
    ),
    (
        PDO_LENGTH_ERROR,
        "PDO not processed due to length error",
        SOURCE_DRIVE,
        _COMM,
        "PDO ignored, warning",
    ),
    (RPDO_TIMEOUT, "RPDO timeout", SOURCE_DRIVE, _COMM, "abort connection option (0x6007)"),
    (SYNC_ERROR, "SYNC lost", SOURCE_DRIVE, _COMM, "abort connection option (0x6007)"),
    (
        ROD_FORCE_LIMIT,
        "rod force limit (0x2011) exceeded",
        SOURCE_DRIVE,
        _MAN,
        "fault reaction (0x605E), then FAULT",
    ),
    (
        POSITION_LIMIT,
        "software position limit (0x607D) exceeded",
        SOURCE_DRIVE,
        _MAN,
        "fault reaction (0x605E), then FAULT",
    ),
    (
        SUP_OVER_STROKE,
        "supervisor: over-stroke",
        SOURCE_CONTROLLER,
        _MAN,
        "halt and hold (category 2)",
    ),
    (
        SUP_ROD_FORCE,
        "supervisor: excessive rod force",
        SOURCE_CONTROLLER,
        _MAN,
        "torque limit; beyond it quick stop, then torque off (category 1)",
    ),
    (
        SUP_ROD_SPEED,
        "supervisor: excessive rod speed",
        SOURCE_CONTROLLER,
        _MAN,
        "halt and hold (category 2)",
    ),
    (
        SUP_RANGE_OF_MOTION,
        "supervisor: posture beyond range of motion",
        SOURCE_CONTROLLER,
        _MAN,
        "halt and hold (category 2)",
    ),
    (
        SUP_FORCE_FIGHT,
        "supervisor: rods fight (no rigid posture fits)",
        SOURCE_CONTROLLER,
        _MAN,
        "quick stop, then torque off (category 1)",
    ),
    (
        SUP_LOST_COMMUNICATION,
        "supervisor: drive communication lost",
        SOURCE_CONTROLLER,
        _COMM,
        "quick stop, then torque off (category 1)",
    ),
    (
        SUP_STEP_OVERRUN,
        "supervisor: control step overrun",
        SOURCE_CONTROLLER,
        _MAN,
        "quick stop, then torque off (category 1); the drives' RPDO deadline backs it up",
    ),
    (
        SUP_SENSOR_FAULT,
        "supervisor: position sensor implausible (jump)",
        SOURCE_CONTROLLER,
        _MAN,
        "stop: that drive torque off (category 0), the others halt and hold (2)",
    ),
    (
        SUP_DRIVE_FAULT,
        "supervisor: a drive reported a fault",
        SOURCE_CONTROLLER,
        _MAN,
        "quick stop of all drives, then torque off (category 1)",
    ),
    (
        SUP_FROZEN_ENCODER,
        "supervisor: encoder frozen while the drive reports motion",
        SOURCE_CONTROLLER,
        _MAN,
        "stop: that drive torque off (category 0), the others halt and hold (2)",
    ),
    (
        SUP_STUCK_LOAD_CELL,
        "supervisor: load cell stuck (identical readings)",
        SOURCE_CONTROLLER,
        _MAN,
        "stop: quick stop, then torque off (category 1)",
    ),
    (
        SUP_TORQUE_IMPLAUSIBLE,
        "supervisor: torque actual differs from the command (runaway)",
        SOURCE_CONTROLLER,
        _MAN,
        "stop: that drive torque off (category 0), the others halt and hold (2)",
    ),
    (
        SUP_LOAD_CELL_MISMATCH,
        "supervisor: load cell disagrees with the motor torque",
        SOURCE_CONTROLLER,
        _MAN,
        "stop: quick stop, then torque off (category 1)",
    ),
)

CODE_NAMES = {}
for _code, _name, _source, _bits, _reaction in CODES:
    CODE_NAMES[_code] = _name
    if ERROR_REGISTER_BITS.get(_code) != _bits:
        raise AssertionError("0x%04X: register bits differ from protocol/emcy.py" % _code)


if set(CODE_NAMES) != set(ERROR_REGISTER_BITS):
    raise AssertionError("protocol/emcy.py and the name table list different codes")
