"""Emergency messages (CiA 301): frame layout, error register bits and the code table.

EMCY (0x080 + node id, 8 bytes): error code u16 | error register 0x1001 u8 | 5 bytes
manufacturer-specific: exohil sends the CiA 402 state at the time, then zeros. Error code
0x0000 announces "error reset / no error" once every error is gone.

The table lists every code exohil sends, who sends it, the error register bits it sets and
the reaction. Drive codes follow CiA 301 / CiA 402 (IEC 61800-7-201); 0xFF00-0xFFFF are
manufacturer-specific: 0xFF1x from the drives, 0xFF0x from the controller's supervisor.
"""

import struct

from protocol.frame import Frame
from protocol.ids import emcy_id

EMCY_FORMAT = "<HBB4s"
EMCY_LENGTH = 8

# Error register 0x1001 bits
ERR_REG_GENERIC = 0x01
ERR_REG_CURRENT = 0x02
ERR_REG_VOLTAGE = 0x04
ERR_REG_TEMPERATURE = 0x08
ERR_REG_COMMUNICATION = 0x10
ERR_REG_DEVICE_PROFILE = 0x20
ERR_REG_MANUFACTURER = 0x80

SOURCE_DRIVE = "drive"
SOURCE_CONTROLLER = "controller"

NO_ERROR = 0x0000
GENERIC = 0x1000
OVER_CURRENT = 0x2310
DC_LINK_OVER_VOLTAGE = 0x3210
DC_LINK_UNDER_VOLTAGE = 0x3220
ENCODER_FAULT = 0x7305
COMMUNICATION = 0x8100  # here: NMT OPERATIONAL left while the power stage was enabled
CAN_OVERRUN = 0x8110
HEARTBEAT_ERROR = 0x8130
PDO_LENGTH_ERROR = 0x8210
RPDO_TIMEOUT = 0x8250
SYNC_ERROR = 0x8700
ROD_FORCE_LIMIT = 0xFF10
POSITION_LIMIT = 0xFF11
SUP_OVER_STROKE = 0xFF01
SUP_ROD_FORCE = 0xFF02
SUP_ROD_SPEED = 0xFF03
SUP_RANGE_OF_MOTION = 0xFF04
SUP_FORCE_FIGHT = 0xFF05
SUP_LOST_COMMUNICATION = 0xFF06
SUP_STEP_OVERRUN = 0xFF07
SUP_SENSOR_FAULT = 0xFF08
SUP_DRIVE_FAULT = 0xFF09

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
    (SUP_OVER_STROKE, "supervisor: over-stroke", SOURCE_CONTROLLER, _MAN, "protective stop"),
    (
        SUP_ROD_FORCE,
        "supervisor: excessive rod force",
        SOURCE_CONTROLLER,
        _MAN,
        "torque limit, then stop",
    ),
    (SUP_ROD_SPEED, "supervisor: excessive rod speed", SOURCE_CONTROLLER, _MAN, "stop"),
    (
        SUP_RANGE_OF_MOTION,
        "supervisor: posture beyond range of motion",
        SOURCE_CONTROLLER,
        _MAN,
        "stop",
    ),
    (
        SUP_FORCE_FIGHT,
        "supervisor: rods fight (no rigid posture fits)",
        SOURCE_CONTROLLER,
        _MAN,
        "stop",
    ),
    (
        SUP_LOST_COMMUNICATION,
        "supervisor: drive communication lost",
        SOURCE_CONTROLLER,
        _COMM,
        "stop",
    ),
    (
        SUP_STEP_OVERRUN,
        "supervisor: control step overrun",
        SOURCE_CONTROLLER,
        _MAN,
        "stop; the drives' RPDO deadline backs it up",
    ),
    (SUP_SENSOR_FAULT, "supervisor: position sensor implausible", SOURCE_CONTROLLER, _MAN, "stop"),
    (
        SUP_DRIVE_FAULT,
        "supervisor: a drive reported a fault",
        SOURCE_CONTROLLER,
        _MAN,
        "stop all drives",
    ),
)

CODE_NAMES = {}
ERROR_REGISTER_BITS = {}
for _code, _name, _source, _bits, _reaction in CODES:
    CODE_NAMES[_code] = _name
    ERROR_REGISTER_BITS[_code] = _bits


def emcy_frame(node_id, error_code, error_register, cia402_state=0):
    if not 0 <= error_code <= 0xFFFF or not 0 <= error_register <= 0xFF:
        raise ValueError("EMCY field out of range")
    if not 0 <= cia402_state <= 0xFF:
        raise ValueError("EMCY state out of range")
    return Frame(
        emcy_id(node_id),
        struct.pack(EMCY_FORMAT, error_code, error_register, cia402_state, b"\x00\x00\x00\x00"),
    )


def parse_emcy(frame):
    """(error_code, error_register, manufacturer bytes) or None if malformed."""
    if not frame.is_classic_standard() or len(frame.data) != EMCY_LENGTH:
        return None
    code, register = struct.unpack("<HB", frame.data[:3])
    return code, register, frame.data[3:]
