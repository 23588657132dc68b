"""Expedited SDO (CiA 301): request/response frames, abort codes, client and server halves.

Every SDO frame has 8 bytes: command specifier | index u16 | subindex u8 | data (4 bytes).
Only expedited transfers (up to 4 bytes) are supported: every object of the exohil
dictionary fits. A segmented or block request is answered with abort 0x05040001.

    download (write) request  0x23/0x27/0x2B/0x2F (4/3/2/1 bytes), 0x22 (size not given)
    download response         0x60
    upload (read) request     0x40
    upload response           0x43/0x47/0x4B/0x4F (4/3/2/1 bytes)
    abort                     0x80, data = abort code u32

The server half (`serve`) takes a request frame and an object dictionary
(protocol/od.py) and returns the response frame; it never raises.
"""

import struct

from protocol.frame import Frame
from protocol.ids import sdo_rx_id, sdo_tx_id

CS_DOWNLOAD_REQUEST = 0x20  # ccs 1
CS_DOWNLOAD_RESPONSE = 0x60  # scs 3
CS_UPLOAD_REQUEST = 0x40  # ccs 2
CS_UPLOAD_RESPONSE = 0x40  # scs 2
CS_ABORT = 0x80  # cs 4
FLAG_EXPEDITED = 0x02
FLAG_SIZE = 0x01

ABORT_TOGGLE = 0x05030000
ABORT_TIMEOUT = 0x05040000
ABORT_COMMAND = 0x05040001
ABORT_UNSUPPORTED_ACCESS = 0x06010000
ABORT_WRITE_ONLY = 0x06010001
ABORT_READ_ONLY = 0x06010002
ABORT_NO_OBJECT = 0x06020000
ABORT_LENGTH_MISMATCH = 0x06070010
ABORT_LENGTH_HIGH = 0x06070012
ABORT_LENGTH_LOW = 0x06070013
ABORT_NO_SUBINDEX = 0x06090011
ABORT_VALUE_RANGE = 0x06090030
ABORT_VALUE_HIGH = 0x06090031
ABORT_VALUE_LOW = 0x06090032
ABORT_MAX_BELOW_MIN = 0x06090036
ABORT_GENERAL = 0x08000000
ABORT_DEVICE_STATE = 0x08000022

ABORT_CODES = (
    (ABORT_TOGGLE, "toggle bit not alternated"),
    (ABORT_TIMEOUT, "SDO protocol timed out"),
    (ABORT_COMMAND, "client/server command specifier not valid or unknown"),
    (ABORT_UNSUPPORTED_ACCESS, "unsupported access to an object"),
    (ABORT_WRITE_ONLY, "attempt to read a write only object"),
    (ABORT_READ_ONLY, "attempt to write a read only object"),
    (ABORT_NO_OBJECT, "object does not exist in the object dictionary"),
    (ABORT_LENGTH_MISMATCH, "data type does not match, length of service parameter does not"),
    (ABORT_LENGTH_HIGH, "data type does not match, length of service parameter too high"),
    (ABORT_LENGTH_LOW, "data type does not match, length of service parameter too low"),
    (ABORT_NO_SUBINDEX, "sub-index does not exist"),
    (ABORT_VALUE_RANGE, "invalid value for parameter (download only)"),
    (ABORT_VALUE_HIGH, "value of parameter written too high (download only)"),
    (ABORT_VALUE_LOW, "value of parameter written too low (download only)"),
    (ABORT_MAX_BELOW_MIN, "maximum value is less than minimum value"),
    (ABORT_GENERAL, "general error"),
    (ABORT_DEVICE_STATE, "data cannot be transferred or stored because of the device state"),
)

ABORT_TEXT = {}
for _code, _text in ABORT_CODES:
    ABORT_TEXT[_code] = _text

RESPONSE_DOWNLOAD = 1
RESPONSE_UPLOAD = 2
RESPONSE_ABORT = 3


def _frame(can_id, command, index, subindex, data4):
    return Frame(can_id, struct.pack("<BHB", command, index, subindex) + data4)


# -- client half ---------------------------------------------------------------------------
def download_request(node_id, index, subindex, data):
    """Expedited write of 1..4 bytes (already encoded little-endian)."""
    n = len(data)
    if not 1 <= n <= 4:
        raise ValueError("expedited SDO carries 1 to 4 bytes")
    command = CS_DOWNLOAD_REQUEST | ((4 - n) << 2) | FLAG_EXPEDITED | FLAG_SIZE
    return _frame(sdo_rx_id(node_id), command, index, subindex, bytes(data) + bytes(4 - n))


def upload_request(node_id, index, subindex):
    return _frame(sdo_rx_id(node_id), CS_UPLOAD_REQUEST, index, subindex, bytes(4))


def abort_frame(can_id, index, subindex, code):
    return _frame(can_id, CS_ABORT, index, subindex, struct.pack("<I", code))


def parse_response(frame):
    """(kind, index, subindex, payload) of a server response, or None if malformed.

    payload: the data bytes of an upload response, the abort code of an abort, None for a
    download response.
    """
    if not frame.is_classic_standard() or len(frame.data) != 8:
        return None
    command = frame.data[0]
    index, subindex = struct.unpack("<HB", frame.data[1:4])
    if command == CS_DOWNLOAD_RESPONSE:
        return RESPONSE_DOWNLOAD, index, subindex, None
    if command == CS_ABORT:
        return RESPONSE_ABORT, index, subindex, struct.unpack("<I", frame.data[4:8])[0]
    if command & 0xE0 == CS_UPLOAD_RESPONSE and command & FLAG_EXPEDITED:
        n = 4 - ((command >> 2) & 3) if command & FLAG_SIZE else 4
        return RESPONSE_UPLOAD, index, subindex, frame.data[4 : 4 + n]
    return None


# -- server half ---------------------------------------------------------------------------
def serve(od, frame, node_id):
    """Response to one request frame addressed to this server; never raises."""
    tx = sdo_tx_id(node_id)
    data = frame.data
    if len(data) < 4:
        return abort_frame(tx, 0, 0, ABORT_COMMAND)
    index = data[1] | (data[2] << 8)
    subindex = data[3]
    if not frame.is_classic_standard() or len(data) != 8:
        return abort_frame(tx, index, subindex, ABORT_COMMAND)
    command = data[0]
    ccs = command & 0xE0
    if ccs == CS_UPLOAD_REQUEST:
        code, raw = od.sdo_read(index, subindex)
        if code:
            return abort_frame(tx, index, subindex, code)
        n = len(raw)
        response = CS_UPLOAD_RESPONSE | ((4 - n) << 2) | FLAG_EXPEDITED | FLAG_SIZE
        return _frame(tx, response, index, subindex, raw + bytes(4 - n))
    if ccs == CS_DOWNLOAD_REQUEST:
        if not command & FLAG_EXPEDITED:
            return abort_frame(tx, index, subindex, ABORT_COMMAND)  # segmented: not supported
        n = 4 - ((command >> 2) & 3) if command & FLAG_SIZE else -1
        code = od.sdo_write(index, subindex, data[4:8], n)
        if code:
            return abort_frame(tx, index, subindex, code)
        return _frame(tx, CS_DOWNLOAD_RESPONSE, index, subindex, bytes(4))
    if ccs == CS_ABORT:
        return None  # the client gave up: nothing to answer
    return abort_frame(tx, index, subindex, ABORT_COMMAND)
