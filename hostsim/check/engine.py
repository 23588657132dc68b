"""The checker: one pass over a trace, each frame handed to the rule families that judge it.

`Checker(node_ids).feed(t_us, msg)` for every python-can message in order, then
`finish(t_end_us)`; `check_trace(path, node_ids)` does both over a file and returns the
`Result`. Memory is constant in the trace's length: per-node state, a bounded SYNC
histogram, the first violations of each rule (context.MAX_KEPT) and the counts of all.
"""

from dataclasses import dataclass, field

from hostsim.check import context as ctx
from hostsim.check import frames as fr
from hostsim.check.cia402_rules import Cia402Rules
from hostsim.check.nmt_rules import NmtRules
from hostsim.check.rules import RULES
from hostsim.check.sdo_rules import SdoRules
from hostsim.check.setup_rules import SetupRules
from hostsim.check.timing import HeartbeatRules, SyncPdoRules
from hostsim.check.trace import open_trace
from protocol import ids, pdo


@dataclass
class Result:
    path: str
    nodes: tuple
    frames: int
    duration_s: float
    findings: ctx.Findings
    sync: dict = field(default_factory=dict)
    skipped: int = 0

    @property
    def ok(self) -> bool:
        return self.findings.total == 0

    def rules(self) -> list[dict]:
        rows = []
        for rule in RULES:
            checks = self.findings.checks[rule.id]
            violations = self.findings.counts[rule.id]
            status = "violated" if violations else ("passed" if checks else "not exercised")
            rows.append(
                {
                    "rule": rule.id,
                    "source": rule.source,
                    "description": rule.description,
                    "checks": checks,
                    "violations": violations,
                    "status": status,
                }
            )
        return rows

    def as_dict(self) -> dict:
        rows = self.rules()
        return {
            "trace": self.path,
            "nodes": list(self.nodes),
            "frames": self.frames,
            "frames_skipped": self.skipped,
            "duration_s": self.duration_s,
            "rules_checked": sum(1 for r in rows if r["checks"]),
            "rules_passed": sum(1 for r in rows if r["status"] == "passed"),
            "rules_violated": sum(1 for r in rows if r["violations"]),
            "violations_total": self.findings.total,
            "violations": [v.as_dict() for v in self.findings.kept],
            "rules": rows,
            "sync": self.sync,
        }


class Checker:
    def __init__(self, node_ids=ids.DRIVE_NODE_IDS, controller_id=ids.CONTROLLER_NODE_ID):
        self.node_ids = tuple(node_ids)
        self.findings = ctx.Findings([r.id for r in RULES])
        self.net = ctx.Network(self.node_ids, controller_id)
        self.frames = fr.FrameRules(self.findings, self.net)
        self.nmt = NmtRules(self.findings, self.net)
        self.sdo = SdoRules(self.findings, self.net)
        self.heartbeat = HeartbeatRules(self.findings, self.net)
        self.cyclic = SyncPdoRules(self.findings, self.net)
        self.cia402 = Cia402Rules(self.findings, self.net)
        self.setup = SetupRules(self.findings, self.net)
        self.sdo.listeners.append(self.setup.transfer)
        self.nmt.start_listeners.append(self.setup.started)
        self.table = fr.classify(self.node_ids, controller_id)
        # COB-IDs of the contract that belong to drives outside the check (--nodes)
        all_drives = fr.classify(ids.DRIVE_NODE_IDS, controller_id)
        self.other = frozenset(set(all_drives) - set(self.table))
        self.last_t = None
        self.skipped = 0

    def feed(self, t, msg) -> None:
        f = self.findings
        if self.last_t is not None and t < self.last_t:
            f.check("TRACE-ORDER")
            f.violate(
                t,
                "TRACE-ORDER",
                msg.arbitration_id,
                "time not before the last frame's",
                f"{self.last_t - t} us earlier",
            )
        self.last_t = t
        can_id = msg.arbitration_id
        f.check("FRAME-ID")
        if msg.is_extended_id or msg.is_remote_frame or msg.is_fd or msg.is_error_frame:
            f.violate(t, "FRAME-ID", can_id, "a classic 11-bit data frame", _flags(msg))
            return
        where = self.table.get(can_id)
        if where is None:
            if can_id in self.other:
                self.skipped += 1
                return
            f.violate(t, "FRAME-ID", can_id, "a COB-ID of the contract", f"0x{can_id:03X}")
            return
        kind, node_id = where
        data = msg.data
        f.check("FRAME-DLC")
        length = self.cyclic.sync_length() if kind == fr.SYNC else fr.LENGTHS[kind]
        if len(data) != length or msg.dlc != length:
            f.violate(
                t,
                "FRAME-DLC",
                can_id,
                f"{fr.KIND_NAMES[kind]} of {length} bytes",
                f"{msg.dlc} bytes",
            )
            # a malformed PDO still came when it came: the timing rules see it, the rules
            # of its contents cannot
            if kind == fr.TPDO1:
                self.cyclic.tpdo1(t, can_id, node_id)
            elif kind == fr.TPDO2:
                self.cyclic.tpdo2(t, can_id, node_id)
            elif kind == fr.RPDO1:
                self.cyclic.rpdo1(t, node_id)
            return
        self._dispatch(t, can_id, kind, node_id, data)

    def _dispatch(self, t, can_id, kind, node_id, data):
        drives = self.net.drives
        if kind == fr.TPDO1:
            drive = drives[node_id]
            self.nmt.drive_frame(t, can_id, drive)
            self.nmt.pdo(t, can_id, drive, "TPDO1")
            values = _TPDO1(data)
            self.frames.tpdo1(t, can_id, values)
            self.cyclic.tpdo1(t, can_id, node_id)
            self.cia402.statusword(t, can_id, node_id, values[0])
        elif kind == fr.RPDO1:
            drive = drives[node_id]
            self.nmt.pdo(t, can_id, drive, "RPDO1")
            values = _RPDO1(data)
            self.frames.rpdo1(t, can_id, node_id, values)
            self.cyclic.rpdo1(t, node_id)
            self.cia402.controlword(t, node_id, values[0])
        elif kind == fr.SYNC:
            self.cyclic.sync(t, can_id, data)
        elif kind == fr.TPDO2:
            drive = drives[node_id]
            self.nmt.drive_frame(t, can_id, drive)
            self.nmt.pdo(t, can_id, drive, "TPDO2")
            self.frames.tpdo2(t, can_id, node_id, _TPDO2(data))
            self.cyclic.tpdo2(t, can_id, node_id)
        elif kind == fr.HEARTBEAT:
            self.frames.heartbeat(t, can_id, data)
            state = data[0] & 0x7F
            if node_id in drives:
                drive = drives[node_id]
                if state == 0:
                    self.setup.booted(node_id)
                self.nmt.heartbeat(t, can_id, drive, state)
            self.heartbeat.heartbeat(t, can_id, node_id, state)
        elif kind == fr.SDO_RX:
            self.nmt.sdo(t, can_id, drives[node_id])
            self.sdo.request(t, can_id, node_id, data)
        elif kind == fr.SDO_TX:
            drive = drives[node_id]
            self.nmt.drive_frame(t, can_id, drive)
            self.nmt.sdo(t, can_id, drive)
            self.sdo.response(t, can_id, node_id, data)
        elif kind == fr.EMCY:
            if node_id in drives:
                self.nmt.drive_frame(t, can_id, drives[node_id])
            self.cia402.emcy(t, can_id, node_id, data)
        elif kind == fr.NMT:
            self.frames.nmt_command(t, can_id, data)
            self.nmt.command(t, data[0], data[1])

    def finish(self, t_end) -> None:
        self.sdo.finish(t_end)
        self.heartbeat.finish(t_end)
        self.cyclic.finish(t_end)
        self.cia402.finish(t_end)


def _flags(msg):
    kinds = []
    if msg.is_extended_id:
        kinds.append("29-bit")
    if msg.is_remote_frame:
        kinds.append("remote")
    if msg.is_fd:
        kinds.append("CAN FD")
    if msg.is_error_frame:
        kinds.append("error frame")
    return ", ".join(kinds) + " frame"


def check_trace(path, node_ids=ids.DRIVE_NODE_IDS, progress=None) -> Result:
    """Check one trace file; raises trace.TraceError if it cannot be read.

    progress(frames) is called now and then (every 4096 frames) for a progress bar."""
    trace = open_trace(path)
    checker = Checker(node_ids)
    t = 0
    for n, (t, msg) in enumerate(trace, 1):
        checker.feed(t, msg)
        if progress is not None and not n & 0xFFF:
            progress(n)
    if trace.frames == 0 and trace.truncated is None:
        from hostsim.check.trace import TraceError

        raise TraceError(f"cannot read {path!r}: no CAN frame in it")
    checker.findings.check("TRACE-WHOLE")
    if trace.truncated is not None:
        checker.findings.violate(
            t, "TRACE-WHOLE", None, "a file that ends in a whole record", trace.truncated
        )
    checker.finish(t)
    checker.findings.check("TRACE-ORDER")
    return Result(
        path=path,
        nodes=checker.node_ids,
        frames=trace.frames,
        duration_s=round(t / 1e6, 6),
        findings=checker.findings,
        sync=checker.cyclic.stats.as_dict(),
        skipped=checker.skipped,
    )


def _unpacker(layout):
    import struct

    unpack = struct.Struct(layout.format).unpack
    return lambda data: unpack(bytes(data))


_TPDO1 = _unpacker(pdo.TPDO1)
_RPDO1 = _unpacker(pdo.RPDO1)
_TPDO2 = _unpacker(pdo.TPDO2)
