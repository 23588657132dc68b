"""Which frame of the contract a CAN frame is, and whether its id, length and values fit.

`classify` maps a COB-ID to (kind, node id) for the controller and the drives of the check
(protocol/ids.py); the FRAME-* rules judge every frame against the layouts of protocol/
(pdo.py, nmt.py, emcy.py, sdo.py) and the ranges of protocol/objects.py. Positions in
increments, torques in per mille of the rated torque, times in microseconds.
"""

from hostsim.check import context as ctx
from protocol import emcy, ids, nmt, objects, pdo

NMT, SYNC, EMCY, TPDO1, RPDO1, TPDO2, SDO_TX, SDO_RX, HEARTBEAT = range(9)
KIND_NAMES = ("NMT", "SYNC", "EMCY", "TPDO1", "RPDO1", "TPDO2", "SDO tx", "SDO rx", "heartbeat")

# the classic data length of each kind (SYNC: see sync_length)
LENGTHS = {
    NMT: 2,
    EMCY: emcy.EMCY_LENGTH,
    TPDO1: pdo.TPDO1_LENGTH,
    RPDO1: pdo.RPDO1_LENGTH,
    TPDO2: pdo.TPDO2_LENGTH,
    SDO_TX: 8,
    SDO_RX: 8,
    HEARTBEAT: 1,
}

# CiA 301's emergency error code classes (the high byte of the code; table "emergency
# error codes"): 0x00 no error, 0x10 generic, 0x20-0x23 current, 0x30-0x33 voltage,
# 0x40-0x42 temperature, 0x50 device hardware, 0x60-0x63 device software, 0x70 additional
# modules, 0x80-0x82 and 0x87 monitoring/communication/protocol (0x87: SYNC, CiA 402), 0x90
# external error, 0xF0 additional functions, 0xFF device specific
EMCY_CLASSES = frozenset(
    (0x00, 0x10, 0x20, 0x21, 0x22, 0x23, 0x30, 0x31, 0x32, 0x33, 0x40, 0x41, 0x42, 0x50)
    + (0x60, 0x61, 0x62, 0x63, 0x70, 0x80, 0x81, 0x82, 0x84, 0x86, 0x87, 0x90, 0xF0, 0xFF)
)

STROKE_MAX_INC = objects.STROKE_INC
# the plant's end stops are stiff springs: a rod pressed on one reads microns past it; the
# same 0.1 mm as `exohil run`'s range check (hostsim/cli/verdict.py), in increments
STROKE_SLACK_INC = 100 * 1024 // 125


def classify(node_ids, controller_id=ids.CONTROLLER_NODE_ID) -> dict:
    """COB-ID -> (kind, node id) for every frame of the contract among these nodes."""
    table = {ids.NMT: (NMT, 0), ids.SYNC: (SYNC, 0)}
    table[ids.emcy_id(controller_id)] = (EMCY, controller_id)
    table[ids.heartbeat_id(controller_id)] = (HEARTBEAT, controller_id)
    for n in node_ids:
        table[ids.emcy_id(n)] = (EMCY, n)
        table[ids.tpdo1_id(n)] = (TPDO1, n)
        table[ids.rpdo1_id(n)] = (RPDO1, n)
        table[ids.tpdo2_id(n)] = (TPDO2, n)
        table[ids.sdo_tx_id(n)] = (SDO_TX, n)
        table[ids.sdo_rx_id(n)] = (SDO_RX, n)
        table[ids.heartbeat_id(n)] = (HEARTBEAT, n)
    return table


def emcy_code_known(code: int) -> bool:
    return code == emcy.NO_ERROR or code in emcy.ERROR_REGISTER_BITS or code >> 8 in EMCY_CLASSES


class FrameRules:
    """FRAME-VALUE for the frames whose values have declared ranges."""

    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network

    def nmt_command(self, t, can_id, data):
        self.f.check("FRAME-VALUE")
        command, node_id = data[0], data[1]
        if command not in nmt.COMMANDS or node_id > 127:
            self.f.violate(
                t,
                "FRAME-VALUE",
                can_id,
                "an NMT command of CiA 301 (0x01, 0x02, 0x80, 0x81, 0x82) to node 0..127",
                f"command 0x{command:02X} to node {node_id}",
            )

    def heartbeat(self, t, can_id, data):
        self.f.check("FRAME-VALUE")
        if data[0] & 0x7F not in nmt.STATES:
            self.f.violate(
                t,
                "FRAME-VALUE",
                can_id,
                "an NMT state (0x00, 0x04, 0x05, 0x7F)",
                f"0x{data[0]:02X}",
            )

    def tpdo1(self, t, can_id, values):
        self.f.check("FRAME-VALUE")
        position = values[1]
        if not -STROKE_SLACK_INC <= position <= STROKE_MAX_INC + STROKE_SLACK_INC:
            self.f.violate(
                t,
                "FRAME-VALUE",
                can_id,
                f"position 0x6064 within the stroke, 0..{STROKE_MAX_INC} inc",
                f"{position} inc",
            )

    def tpdo2(self, t, can_id, node_id, values):
        self.f.check("FRAME-VALUE")
        limit = self.net.drives[node_id].param(ctx.MAX_TORQUE)
        torque, code = values[1], values[2]
        if abs(torque) > limit:
            self.f.violate(
                t,
                "FRAME-VALUE",
                can_id,
                f"torque actual 0x6077 within +-{limit} per mille (0x6072)",
                f"{torque} per mille",
            )
        if not emcy_code_known(code):
            self.f.violate(
                t,
                "FRAME-VALUE",
                can_id,
                "error code 0x603F 0 or an EMCY code of CiA 301",
                f"0x{code:04X}",
            )

    def rpdo1(self, t, can_id, node_id, values):
        self.f.check("FRAME-VALUE")
        limit = self.net.drives[node_id].param(ctx.MAX_TORQUE)
        if abs(values[1]) > limit:
            self.f.violate(
                t,
                "FRAME-VALUE",
                can_id,
                f"target torque 0x6071 within +-{limit} per mille (0x6072)",
                f"{values[1]} per mille",
            )
