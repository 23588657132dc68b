"""CANopen master of the four drives: NMT boot-up, SYNC production, CiA 402 enable sequence.

Owns what the controller knows of each drive's communication state: whether it has booted,
its NMT state from its heartbeat, its CiA 402 state from the statusword of its last TPDO1,
and whether that TPDO1 belongs to the current cycle (with a SYNC counter, 0x1019 > 0, only
a TPDO1 whose statusword bits 14-15 echo the current SYNC's counter does: a late one is
counted in `late_tpdo1` and leaves the rod stale). Real-time work (SYNC, PDOs) and the
asynchronous NMT work are kept apart: `on_frame` only records, the controller's cycle
decides.

Boot sequence: wait for the boot-up message (a heartbeat carrying state 0) of every drive;
an ordinary heartbeat does not count, so that heartbeats forged before boot cannot start
the configuration. Configure each drive by expedited SDO (one request in flight per drive,
`SDO_TIMEOUT_US` each): check the device type and the supported modes, write the mode of
operation (10, cyclic synchronous torque), heartbeat producer and consumer, RPDO deadline,
abort connection and quick stop options and the torque limit; then NMT start (all nodes).
An abort, a wrong value or a timeout fails the configuration: no NMT start, no SYNC.
`restart()` forgets every drive for a new boot (the controller sends NMT reset node).

Frames the master does not expect are ignored and counted per reason (`ignored_frames`),
never acted on: anything from a node that is not one of the drives, an SDO response while
no request to that node is outstanding or that does not answer the outstanding request
(its index, subindex and kind; an abort counts only for the outstanding object), and
frames that only this master sends (NMT commands, SYNC, RPDO1, SDO requests to the drives,
its own EMCY or heartbeat id), which on the bus mean another master. Malformed frames are
`rejected_frames`. A CAN frame carries no sender, so a forged frame with a drive's id and the
right content cannot be told apart; what is ignored here is what no honest drive sends.

A drive drops out when, after the NMT start, it sends a boot-up (it was reset or lost
power) or, having reported OPERATIONAL since the start, a heartbeat with another state:
`lost_drive()` names it for the controller.

Enable sequence, per drive, one controlword per cycle from the state in its statusword:
SWITCH ON DISABLED -> shutdown (0x06); READY TO SWITCH ON or SWITCHED ON -> enable
operation (0x0F, which CiA 402 takes as switch on + enable); OPERATION ENABLED -> 0x0F.
A drive in FAULT is not reset here: fault reset is an explicit decision.

Units: times are stamps of the firmware's wrapping 32-bit microsecond timebase
(firmware/timebase.py), compared only through ticks_diff.
"""

from firmware.timebase import ticks_add, ticks_diff
from protocol import cia402, ids, nmt, pdo, sdo
from protocol.contract import SDO_TIMEOUT_US
from protocol.frame import Frame

N = ids.N_RODS

# why a frame was ignored (index into CanopenMaster.ignored_frames)
IGNORED_UNKNOWN_NODE = 0  # EMCY, TPDO, SDO response or heartbeat of a node that is no drive
IGNORED_SDO_UNEXPECTED = 1  # SDO response while no request to that drive is outstanding
IGNORED_SDO_MISMATCH = 2  # SDO response to another object or of another kind
IGNORED_FOREIGN_MASTER = 3  # a frame only this master sends: NMT, SYNC, RPDO1, SDO request
IGNORED_REASONS = ("unknown node", "unexpected SDO", "mismatched SDO", "foreign master")

# names of the objects a set-up step may check, for the operator's text
OBJECT_NAMES = {0x1000: "device type", 0x1018: "identity", 0x6502: "supported drive modes"}


def check_sdo_setup(steps):
    """Refuse a set-up list whose values do not fit their size (MicroPython's to_bytes
    would truncate them silently)."""
    for index, subindex, value, mask, size in steps:
        if not 1 <= size <= 4 or not 0 <= value < (1 << (8 * size)) or mask < 0:
            raise ValueError("SDO set-up 0x%04X:%d does not fit %d bytes" % (index, subindex, size))


class DriveLink:
    """What the master knows of one drive."""

    def __init__(self):
        self.booted = False  # its boot-up came (since the last restart)
        self.nmt_state = -1  # from its last heartbeat, -1: none yet
        self.operational_seen = False  # it reported OPERATIONAL since the NMT start
        self.dropped = False  # it sent a boot-up after the NMT start
        self.statusword = 0
        self.state = cia402.UNKNOWN
        self.position_inc = 0
        self.force_dN = 0
        self.tpdo1_cycle = -1
        self.last_heard_us = 0
        self.heartbeat_us = 0  # arrival of the last heartbeat (or boot-up)
        self.heartbeat_count = 0  # heartbeats so far, modulo 2^30 (a new one changes it)
        self.velocity_actual_inc_s = 0  # TPDO2 0x606C
        self.torque_actual_permille = 0  # TPDO2 0x6077
        self.tpdo2_cycle = -1
        self.sdo_step = 0
        self.sdo_pending = False  # a request is in flight
        self.sdo_sent_us = 0
        self.sdo_index = 0  # the outstanding request: object, subindex and kind
        self.sdo_subindex = 0
        self.sdo_upload = False
        self.sdo_response = None


class CanopenMaster:
    def __init__(self, node_id=ids.CONTROLLER_NODE_ID, sdo_setup=(), sync_counter_overflow=0):
        if sync_counter_overflow == 1 or not 0 <= sync_counter_overflow <= 240:
            raise ValueError("SYNC counter overflow must be 0 (no counter) or 2..240")
        check_sdo_setup(sdo_setup)
        self.node_id = node_id
        self.sdo_setup = sdo_setup
        self.sync_counter_overflow = sync_counter_overflow
        self.cycle = -1
        self.rejected_frames = 0
        self.late_tpdo1 = 0  # TPDO1 whose SYNC counter echo is not the current SYNC's
        self.ignored_frames = [0] * len(IGNORED_REASONS)
        self.emcy_log = []  # (now_us, node_id, error_code), bounded
        self.emcy_log_max = 32
        self.emcy_count = 0
        self.restart()

    def restart(self):
        """Forget every drive and the configuration, for a new boot (the counters stay)."""
        self.drives = [DriveLink() for _ in range(N)]
        self.sync_counter = 0
        self.started = False
        self.lost_rod = -1  # the first drive that dropped out since the start
        self.config_error = None  # (node_id, index, subindex, abort code or 0) once failed
        self.config_got = None  # the value a failed check read (None: none read)

    def ignored_total(self):
        total = 0
        for count in self.ignored_frames:
            total += count
        return total

    def _ignore(self, reason):
        self.ignored_frames[reason] += 1
        return -1

    def on_frame(self, frame, now_us):
        """Record a received frame; returns the rod index whose TPDO1 it was, else -1."""
        if not frame.is_classic_standard():
            self.rejected_frames += 1
            return -1
        can_id = frame.can_id
        function, node = ids.split_cob_id(can_id)
        rod = ids.drive_index(node)
        if function == ids.TPDO1_BASE and rod >= 0:  # the hot path: every drive, every cycle
            values = pdo.unpack_tpdo1(frame)
            if values is None:
                self.rejected_frames += 1
                return -1
            link = self.drives[rod]
            if self.sync_counter_overflow and (
                values[0] >> cia402.SW_SYNC_ECHO_SHIFT != self.sync_counter & 3
            ):
                # the sample of an earlier SYNC, late: not this cycle's feedback (stale)
                self.late_tpdo1 += 1
                return -1
            link.statusword, link.position_inc, link.force_dN = values
            link.state = cia402.state_from_statusword(link.statusword)
            link.tpdo1_cycle = self.cycle
            link.last_heard_us = now_us
            return rod
        if can_id == ids.NMT or can_id == ids.SYNC or node == self.node_id:
            return self._ignore(IGNORED_FOREIGN_MASTER)
        if function == ids.RPDO1_BASE or function == ids.SDO_RX_BASE:
            # frames to the drives that only this master sends (any node id)
            return self._ignore(IGNORED_FOREIGN_MASTER)
        if rod < 0:
            if (
                function == ids.EMCY_BASE
                or function == ids.TPDO1_BASE
                or function == ids.TPDO2_BASE
                or function == ids.SDO_TX_BASE
                or function == ids.HEARTBEAT_BASE
            ):
                return self._ignore(IGNORED_UNKNOWN_NODE)
            return -1
        link = self.drives[rod]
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
            if state == nmt.STATE_BOOTUP:
                link.booted = True
                if self.started:
                    link.dropped = True
            elif state == nmt.STATE_OPERATIONAL and self.started:
                link.operational_seen = True
            # (dropped and operational_seen are only set once started)
            lost = link.dropped or (link.operational_seen and state != nmt.STATE_OPERATIONAL)
            if lost and self.lost_rod < 0:
                self.lost_rod = rod
            link.nmt_state = state
            link.last_heard_us = now_us
            link.heartbeat_us = now_us
            link.heartbeat_count = (link.heartbeat_count + 1) & 0x3FFFFFFF
            return -1
        if function == ids.EMCY_BASE:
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
            if response is None:
                self.rejected_frames += 1
                return -1
            if not link.sdo_pending or link.sdo_response is not None:
                return self._ignore(IGNORED_SDO_UNEXPECTED)
            kind, index, subindex, _payload = response
            if index != link.sdo_index or subindex != link.sdo_subindex:
                return self._ignore(IGNORED_SDO_MISMATCH)
            expected = sdo.RESPONSE_UPLOAD if link.sdo_upload else sdo.RESPONSE_DOWNLOAD
            if kind != expected and kind != sdo.RESPONSE_ABORT:
                return self._ignore(IGNORED_SDO_MISMATCH)
            link.sdo_response = response
        return -1

    def lost_drive(self):
        """The first drive that dropped out since the NMT start (a boot-up, or a state
        other than OPERATIONAL after it had reported OPERATIONAL), else -1."""
        return self.lost_rod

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
            if link.sdo_pending:
                response = link.sdo_response
                if response is None:
                    if ticks_diff(now_us, link.sdo_sent_us) >= SDO_TIMEOUT_US:
                        self.config_error = (node_id, index, subindex, sdo.ABORT_TIMEOUT)
                    continue
                link.sdo_response = None
                link.sdo_pending = False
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
            link.sdo_pending = True
            link.sdo_sent_us = now_us
            link.sdo_index = index
            link.sdo_subindex = subindex
            link.sdo_upload = mask != 0
        return out

    def _accept(self, node_id, response, index, subindex, value, mask):
        """A response that answers the outstanding request (on_frame matched it)."""
        kind, _index, _subindex, payload = response
        if kind == sdo.RESPONSE_ABORT:
            self.config_error = (node_id, index, subindex, payload)
            return False
        if mask:
            got = int.from_bytes(bytes(payload), "little") if payload else None
            if got is None or got & mask != value:
                self.config_got = got
                self.config_error = (node_id, index, subindex, 0)
                return False
        return True

    def config_error_text(self):
        """The operator's text for the failed configuration (config_error set)."""
        node, index, subindex, code = self.config_error
        if code:
            return "SDO set-up of drive %d failed at 0x%04X:%d (abort 0x%08X)" % (
                node,
                index,
                subindex,
                code,
            )
        value = 0
        mask = 0
        for i, s, v, m, _size in self.sdo_setup:
            if i == index and s == subindex and m:
                value = v
                mask = m
                break
        what = "drive %d %s 0x%04X:%d" % (node, OBJECT_NAMES.get(index, "object"), index, subindex)
        if self.config_got is None:
            text = "%s gave no value" % what
        else:
            text = "%s is 0x%08X" % (what, self.config_got)
        text += ", expected 0x%08X" % value
        if mask != 0xFFFFFFFF:
            text += " under mask 0x%08X" % mask
        return text

    def sdo_deadline_us(self):
        """Stamp of the earliest SDO timeout still pending, or None."""
        t = None
        for link in self.drives:
            if link.sdo_pending:
                due = ticks_add(link.sdo_sent_us, SDO_TIMEOUT_US)
                if t is None or ticks_diff(due, t) < 0:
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

    def reset_frame(self):
        """NMT reset node of all nodes: every drive boots again (see restart())."""
        return nmt.command_frame(nmt.CMD_RESET_NODE, nmt.ALL_NODES)

    def sync_frame(self):
        self.cycle = (self.cycle + 1) & 0x3FFFFFFF  # a cycle number, wrapping in int32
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
