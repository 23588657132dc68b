"""CANopen master of the four drives: NMT boot-up, SYNC production, CiA 402 enable sequence.

Owns what the controller knows of each drive's communication state: whether it has booted,
its NMT state from its heartbeat, its CiA 402 state from the statusword of its last TPDO1,
and whether that TPDO1 belongs to the current cycle. Real-time work (SYNC, PDOs) and the
asynchronous NMT work are kept apart: `on_frame` only records, the controller's cycle
decides.

Boot sequence: wait for the boot-up (or any heartbeat) of every drive; configure each
drive by expedited SDO (one request in flight per drive, `SDO_TIMEOUT_US` each): check
the device type and the supported modes, write the mode of operation (10, cyclic
synchronous torque), heartbeat producer and consumer, RPDO deadline, abort connection and
quick stop options and the torque limit; then NMT start (all nodes). An abort, a wrong
value or a timeout fails the configuration: no NMT start, no SYNC.

Enable sequence, per drive, one controlword per cycle from the state in its statusword:
SWITCH ON DISABLED -> shutdown (0x06); READY TO SWITCH ON or SWITCHED ON -> enable
operation (0x0F, which CiA 402 takes as switch on + enable); OPERATION ENABLED -> 0x0F.
A drive in FAULT is not reset here: fault reset is an explicit decision.

Units: times in integer microseconds.
"""

from protocol import cia402, ids, nmt, pdo, sdo
from protocol.contract import SDO_TIMEOUT_US
from protocol.frame import Frame

N = ids.N_RODS


def check_sdo_setup(steps):
    """Refuse a set-up list whose values do not fit their size (MicroPython's to_bytes
    would truncate them silently)."""
    for index, subindex, value, mask, size in steps:
        if not 1 <= size <= 4 or not 0 <= value < (1 << (8 * size)) or mask < 0:
            raise ValueError("SDO set-up 0x%04X:%d does not fit %d bytes" % (index, subindex, size))


class DriveLink:
    """What the master knows of one drive."""

    def __init__(self):
        self.booted = False
        self.nmt_state = -1
        self.statusword = 0
        self.state = cia402.UNKNOWN
        self.position_inc = 0
        self.force_dN = 0
        self.tpdo1_cycle = -1
        self.velocity_actual_inc_s = 0  # TPDO2 0x606C
        self.torque_actual_permille = 0  # TPDO2 0x6077
        self.tpdo2_cycle = -1
        self.last_heard_us = -1
        self.heartbeat_us = -1  # arrival of the last heartbeat (or boot-up)
        self.sdo_step = 0
        self.sdo_sent_us = -1  # -1: no request in flight
        self.sdo_response = None


class CanopenMaster:
    def __init__(self, node_id=ids.CONTROLLER_NODE_ID, sdo_setup=(), sync_counter_overflow=0):
        if sync_counter_overflow == 1 or not 0 <= sync_counter_overflow <= 240:
            raise ValueError("SYNC counter overflow must be 0 (no counter) or 2..240")
        check_sdo_setup(sdo_setup)
        self.node_id = node_id
        self.drives = [DriveLink() for _ in range(N)]
        self.sdo_setup = sdo_setup
        self.sync_counter_overflow = sync_counter_overflow
        self.sync_counter = 0
        self.cycle = -1
        self.started = False
        self.rejected_frames = 0
        self.emcy_log = []  # (now_us, node_id, error_code), bounded
        self.emcy_log_max = 32
        self.emcy_count = 0
        self.config_error = None  # (node_id, index, subindex, abort code or 0) once failed

    def on_frame(self, frame, now_us):
        """Record a received frame; returns the rod index whose TPDO1 it was, else -1."""
        if not frame.is_classic_standard():
            self.rejected_frames += 1
            return -1
        function, node = ids.split_cob_id(frame.can_id)
        rod = ids.drive_index(node)
        if rod < 0:
            return -1
        link = self.drives[rod]
        if function == ids.TPDO1_BASE:
            values = pdo.unpack_tpdo1(frame)
            if values is None:
                self.rejected_frames += 1
                return -1
            link.statusword, link.position_inc, link.force_dN = values
            link.state = cia402.state_from_statusword(link.statusword)
            link.tpdo1_cycle = self.cycle
            link.last_heard_us = now_us
            return rod
        if function == ids.TPDO2_BASE:
            values = pdo.unpack_tpdo2(frame)
            if values is None:
                self.rejected_frames += 1
                return -1
            link.velocity_actual_inc_s, link.torque_actual_permille, _ = values
            link.tpdo2_cycle = self.cycle
            return -1
        if function == ids.HEARTBEAT_BASE:
            state = nmt.parse_heartbeat(frame)
            if state is None:
                self.rejected_frames += 1
                return -1
            link.booted = True
            link.nmt_state = state
            link.last_heard_us = now_us
            link.heartbeat_us = now_us
            return -1
        if function == ids.EMCY_BASE and frame.can_id != ids.SYNC:
            if len(frame.data) != 8:
                self.rejected_frames += 1
                return -1
            code = frame.data[0] | (frame.data[1] << 8)
            self.emcy_count += 1
            if len(self.emcy_log) < self.emcy_log_max:
                self.emcy_log.append((now_us, node, code))
            return -1
        if function == ids.SDO_TX_BASE:
            response = sdo.parse_response(frame)
            if response is None or link.sdo_sent_us < 0:
                self.rejected_frames += 1
                return -1
            link.sdo_response = response
        return -1

    # -- SDO configuration ---------------------------------------------------------------
    def configured(self):
        for link in self.drives:
            if link.sdo_step < len(self.sdo_setup):
                return False
        return True

    def configure(self, now_us):
        """Advance each drive's SDO set-up; returns the requests to send now."""
        out = []
        steps = self.sdo_setup
        for rod in range(N):
            link = self.drives[rod]
            if self.config_error is not None or link.sdo_step >= len(steps):
                continue
            node_id = rod + 1
            index, subindex, value, mask, size = steps[link.sdo_step]
            if link.sdo_sent_us >= 0:
                response = link.sdo_response
                if response is None:
                    if now_us - link.sdo_sent_us >= SDO_TIMEOUT_US:
                        self.config_error = (node_id, index, subindex, sdo.ABORT_TIMEOUT)
                    continue
                link.sdo_response = None
                link.sdo_sent_us = -1
                if not self._accept(node_id, response, index, subindex, value, mask):
                    continue
                link.sdo_step += 1
                if link.sdo_step >= len(steps):
                    continue
                index, subindex, value, mask, size = steps[link.sdo_step]
            if mask:
                out.append(sdo.upload_request(node_id, index, subindex))
            else:
                out.append(
                    sdo.download_request(node_id, index, subindex, value.to_bytes(size, "little"))
                )
            link.sdo_sent_us = now_us
        return out

    def _accept(self, node_id, response, index, subindex, value, mask):
        kind, r_index, r_sub, payload = response
        if kind == sdo.RESPONSE_ABORT:
            self.config_error = (node_id, index, subindex, payload)
            return False
        if r_index != index or r_sub != subindex:
            self.config_error = (node_id, index, subindex, sdo.ABORT_GENERAL)
            return False
        if mask:
            if kind != sdo.RESPONSE_UPLOAD or not payload:
                got = None
            else:
                got = int.from_bytes(bytes(payload), "little")
            if got is None or got & mask != value:
                self.config_error = (node_id, index, subindex, 0)
                return False
        elif kind != sdo.RESPONSE_DOWNLOAD:
            self.config_error = (node_id, index, subindex, sdo.ABORT_GENERAL)
            return False
        return True

    def sdo_deadline_us(self):
        """Earliest SDO timeout still pending, or -1."""
        t = -1
        for link in self.drives:
            if link.sdo_sent_us >= 0:
                due = link.sdo_sent_us + SDO_TIMEOUT_US
                if t < 0 or due < t:
                    t = due
        return t

    def all_booted(self):
        for link in self.drives:
            if not link.booted:
                return False
        return True

    def start_frame(self):
        """NMT start of all nodes; call once every drive has booted."""
        self.started = True
        return nmt.command_frame(nmt.CMD_START, nmt.ALL_NODES)

    def sync_frame(self):
        self.cycle += 1
        if not self.sync_counter_overflow:
            return Frame(ids.SYNC, b"")
        self.sync_counter += 1
        if self.sync_counter > self.sync_counter_overflow:
            self.sync_counter = 1
        return Frame(ids.SYNC, bytes((self.sync_counter,)))

    def all_tpdo1_in(self):
        for link in self.drives:
            if link.tpdo1_cycle != self.cycle:
                return False
        return True

    def all_enabled(self):
        for link in self.drives:
            if link.state != cia402.OPERATION_ENABLED:
                return False
        return True

    def enable_controlword(self, rod):
        return cia402.enable_controlword(self.drives[rod].state)

    def reset_controlword(self, rod):
        """Fault reset (a rising edge of bit 7 after the quick stop word) for a faulted drive,
        disable voltage for the others so that every drive restarts its enable sequence."""
        return cia402.reset_controlword(self.drives[rod].state)
