"""Emergency messages (CiA 301): frame layout, the codes and their error register bits.

EMCY (0x080 + node id, 8 bytes): error code u16 | error register 0x1001 u8 | 5 bytes
manufacturer-specific: exohil sends the CiA 402 state at the time, then zeros. Error code
0x0000 announces "error reset / no error" once every error is gone.

Drive codes follow CiA 301 / CiA 402 (IEC 61800-7-201); 0xFF00-0xFFFF are
manufacturer-specific: 0xFF1x from the drives, 0xFF0x from the controller's supervisor.
This module is what the firmware needs (codes, register bits, pack/parse); the table of
names, sources and reactions is host-only, in protocol/emcy_names.py (as text it would cost
the firmware about 9 KB of MicroPython heap).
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
SUP_FROZEN_ENCODER = 0xFF0A
SUP_STUCK_LOAD_CELL = 0xFF0B
SUP_TORQUE_IMPLAUSIBLE = 0xFF0C
SUP_LOAD_CELL_MISMATCH = 0xFF0D

_G = ERR_REG_GENERIC
_COMM = ERR_REG_GENERIC | ERR_REG_COMMUNICATION
_MAN = ERR_REG_GENERIC | ERR_REG_MANUFACTURER

# error register 0x1001 bits each code sets (protocol/emcy_names.py checks it has them all)
ERROR_REGISTER_BITS = {
    NO_ERROR: 0,
    GENERIC: _G,
    OVER_CURRENT: _G | ERR_REG_CURRENT,
    DC_LINK_OVER_VOLTAGE: _G | ERR_REG_VOLTAGE,
    DC_LINK_UNDER_VOLTAGE: _G | ERR_REG_VOLTAGE,
    ENCODER_FAULT: _G | ERR_REG_DEVICE_PROFILE,
    COMMUNICATION: _COMM,
    CAN_OVERRUN: _COMM,
    HEARTBEAT_ERROR: _COMM,
    PDO_LENGTH_ERROR: _COMM,
    RPDO_TIMEOUT: _COMM,
    SYNC_ERROR: _COMM,
    ROD_FORCE_LIMIT: _MAN,
    POSITION_LIMIT: _MAN,
    SUP_OVER_STROKE: _MAN,
    SUP_ROD_FORCE: _MAN,
    SUP_ROD_SPEED: _MAN,
    SUP_RANGE_OF_MOTION: _MAN,
    SUP_FORCE_FIGHT: _MAN,
    SUP_LOST_COMMUNICATION: _COMM,
    SUP_STEP_OVERRUN: _MAN,
    SUP_SENSOR_FAULT: _MAN,
    SUP_DRIVE_FAULT: _MAN,
    SUP_FROZEN_ENCODER: _MAN,
    SUP_STUCK_LOAD_CELL: _MAN,
    SUP_TORQUE_IMPLAUSIBLE: _MAN,
    SUP_LOAD_CELL_MISMATCH: _MAN,
}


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
