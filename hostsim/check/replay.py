"""`exohil replay`: one side of a recorded trace against our emulation of the other side.

`replay(path, as_side)`: with `as_side="drives"` the recorded controller's frames (NMT,
SYNC, RPDO1, SDO requests, its heartbeat and EMCY) are sent, at their recorded times, to
our four emulated drives on the lockstep bus, and what our drives answer is compared with
what the recorded drives sent. With `as_side="controller"` the recorded drives' frames go
to our controller firmware (every other node of ours stays silent), and its frames are
compared with the recorded controller's: a vendor's drive trace then shows what our
firmware would have done.

Time: virtual microseconds. The recorded trace is shifted so that its first boot-up is
delivered when our first drive's would be (DriveConfig.boot_time_us after power-on, plus
that frame's time on the bus); a trace without a boot-up starts just after our drives
booted. Each recorded frame is queued one frame time before its recorded delivery, so that
on an idle bus it arrives exactly then.

What is compared, as streams of events per node (a change or an answer, never every
cyclic frame, so memory stays bounded by the session's events, not its length):
- drives: the CiA 402 state of each TPDO1 statusword (changes), heartbeat NMT states
  (changes), EMCY codes, SDO answers (command, index, sub-index, data), and the number of
  TPDO1 and TPDO2 frames;
- controller: each drive's RPDO1 controlword (changes), NMT commands, SDO requests, EMCY
  codes, heartbeat states (changes) and the number of SYNC frames.
Two streams diverge where one has an event the other lacks, where the values differ, or
where the same event comes more than one cycle plus the TPDO1 deadline apart (the time a
commanded state change may take, context.Network.reaction_us). The first divergence of
each stream is reported (what follows it usually follows from it) with the counts.
"""

from collections import deque

from hostsim.canio import from_message
from hostsim.check.trace import open_trace
from hostsim.drive.node import DriveConfig
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import SCENARIOS
from protocol import cia402, contract, ids, nmt, units
from protocol.busload import frame_bits_to_eof

SIDES = ("controller", "drives")
MAX_EVENTS = 100000  # per stream; a session has a few hundred
_LOOKAHEAD = 10000  # frames read ahead to find the first boot-up


def sender_side(can_id, controller_id=ids.CONTROLLER_NODE_ID):
    """Which side of the contract sends a frame with this COB-ID, or None."""
    base, node = ids.split_cob_id(can_id)
    if can_id in (ids.NMT, ids.SYNC) or node == controller_id:
        return "controller"
    if node not in ids.DRIVE_NODE_IDS:
        return None
    if base in (ids.RPDO1_BASE, ids.SDO_RX_BASE):
        return "controller"
    if base in (ids.EMCY_BASE, ids.TPDO1_BASE, ids.TPDO2_BASE, ids.SDO_TX_BASE):
        return "drives"
    if base == ids.HEARTBEAT_BASE:
        return "drives"
    return None


class Events:
    """The events of one side's frames, per stream (bounded)."""

    def __init__(self, side, controller_id=ids.CONTROLLER_NODE_ID):
        self.side = side
        self.controller_id = controller_id
        self.streams = {}
        self.counts = {}
        self._last = {}

    def _add(self, key, t, value, changes_only=False):
        if changes_only:
            if self._last.get(key) == value:
                return
            self._last[key] = value
        events = self.streams.setdefault(key, [])
        if len(events) < MAX_EVENTS:
            events.append((t, value))

    def _count(self, key):
        self.counts[key] = self.counts.get(key, 0) + 1

    def frame(self, t, frame):
        can_id, data = frame.can_id, frame.data
        if sender_side(can_id, self.controller_id) != self.side:
            return
        base, node = ids.split_cob_id(can_id)
        if can_id == ids.SYNC:
            self._count("SYNC frames")
        elif can_id == ids.NMT and len(data) == 2:
            self._add("NMT commands", t, f"0x{data[0]:02X} to node {data[1]}")
        elif base == ids.HEARTBEAT_BASE and len(data) == 1:
            state = nmt.STATE_NAMES.get(data[0] & 0x7F, f"0x{data[0]:02X}")
            self._add(f"node {node} NMT state", t, state, changes_only=data[0] != 0)
        elif base == ids.EMCY_BASE and len(data) >= 3:
            self._add(f"node {node} EMCY", t, f"0x{data[0] | data[1] << 8:04X}")
        elif base == ids.TPDO1_BASE and len(data) >= 2:
            self._count(f"drive {node} TPDO1 frames")
            state = cia402.state_from_statusword(data[0] | data[1] << 8)
            self._add(f"drive {node} CiA 402 state", t, cia402.STATE_NAMES[state], True)
        elif base == ids.TPDO2_BASE:
            self._count(f"drive {node} TPDO2 frames")
        elif base == ids.RPDO1_BASE and len(data) >= 2:
            self._add(f"drive {node} controlword", t, f"0x{data[0] | data[1] << 8:04X}", True)
        elif base in (ids.SDO_TX_BASE, ids.SDO_RX_BASE):
            what = "SDO answers" if base == ids.SDO_TX_BASE else "SDO requests"
            self._add(f"drive {node} {what}", t, bytes(data).hex())


def compare(recorded: Events, ours: Events, bound_us: int) -> list[dict]:
    """The first divergence of every stream, in time order."""
    found = []
    for key in sorted(set(recorded.streams) | set(ours.streams)):
        a = recorded.streams.get(key, [])
        b = ours.streams.get(key, [])
        for i in range(max(len(a), len(b))):
            if i >= len(b):
                found.append(_divergence(a[i][0], key, "missing", a[i][1], None))
                break
            if i >= len(a):
                found.append(_divergence(b[i][0], key, "extra", None, b[i][1]))
                break
            (ta, va), (tb, vb) = a[i], b[i]
            if va != vb:
                found.append(_divergence(min(ta, tb), key, "value", va, vb, ta, tb))
                break
            if abs(ta - tb) > bound_us:
                found.append(_divergence(min(ta, tb), key, "timing", va, vb, ta, tb))
                break
    for key in sorted(set(recorded.counts) | set(ours.counts)):
        na, nb = recorded.counts.get(key, 0), ours.counts.get(key, 0)
        # the last cycle may be cut off by the end of the trace: one frame either way
        if abs(na - nb) > 1:
            found.append(_divergence(None, key, "count", na, nb))
    found.sort(key=lambda d: (d["time_us"] is None, d["time_us"] or 0))
    return found


def _divergence(t, key, kind, recorded, ours, t_recorded=None, t_ours=None):
    d = {"time_us": t, "stream": key, "kind": kind, "recorded": recorded, "ours": ours}
    if t_recorded is not None:
        d["recorded_time_us"] = t_recorded
        d["our_time_us"] = t_ours
    return d


class ReplayNode:
    """The recorded frames of one side as a node (protocol/node.py): each is queued one
    frame time before its recorded delivery; it hears nothing. Frames of the other side
    that it reads past go to `recorded` (an Events of that side)."""

    def __init__(self, messages, side, offset_us, bus, recorded: Events):
        self.name = "replay"
        self._messages = messages
        self.side = side
        self.offset_us = offset_us
        self.bus = bus
        self.recorded = recorded
        self.sent = 0
        self.last_us = 0
        self._next = None
        self._pull()

    def _pull(self):
        self._next = None
        for t, msg in self._messages:
            frame = from_message(msg)
            t += self.offset_us
            self.last_us = t
            if sender_side(frame.can_id) == self.side:
                bits = frame_bits_to_eof(frame.can_id, frame.data)
                self._next = (max(0, t - self.bus.bits_to_us(bits)), frame)
                return
            self.recorded.frame(t, frame)

    def receive(self, frame, now_us):
        return False

    def next_step_us(self):
        return None if self._next is None else self._next[0]

    def step(self, now_us):
        out = []
        while self._next is not None and self._next[0] <= now_us:
            out.append(self._next[1])
            self.sent += 1
            self._pull()
        return out


class _Silent:
    """A node that is not there (our drives when the recorded drives are replayed)."""

    name = "absent"

    def receive(self, frame, now_us):
        return False

    def next_step_us(self):
        return None

    def step(self, now_us):
        return []


def _aligned(trace):
    """(messages, offset_us): the trace's messages, and the shift that puts its first
    boot-up where our first drive's comes."""
    it = iter(trace)
    ahead = deque()
    boot = None
    for t, msg in it:
        ahead.append((t, msg))
        base, node = ids.split_cob_id(msg.arbitration_id)
        is_boot = base == ids.HEARTBEAT_BASE and node in ids.DRIVE_NODE_IDS
        if is_boot and len(msg.data) == 1 and msg.data[0] == nmt.STATE_BOOTUP:
            boot = (t, msg)
            break
        if len(ahead) >= _LOOKAHEAD:
            break
    boot_us = DriveConfig().boot_time_us
    if boot is None:
        offset = boot_us + 1000 - (ahead[0][0] if ahead else 0)
    else:
        bits = frame_bits_to_eof(boot[1].arbitration_id, b"\x00")
        offset = boot_us + -(-bits * 1_000_000 // units.DEFAULT_BITRATE) - boot[0]

    def messages():
        while ahead:
            yield ahead.popleft()
        yield from it

    return messages(), offset


def replay(path, as_side, seed=0):
    """Replay the other side of `path` against our `as_side`; returns the result dict."""
    if as_side not in SIDES:
        raise ValueError(f"--as takes controller or drives, not {as_side!r}")
    replayed = "controller" if as_side == "drives" else "drives"
    trace = open_trace(path)
    messages, offset = _aligned(trace)
    runner = LockstepRunner(SCENARIOS["nominal"](), RunConfig(duration_s=1.0, seed=seed))
    # the run's per-cycle recorder grows with the run; a replay needs none of it
    runner.listeners.remove(runner.recorder.on_frame)
    runner.control_probes.clear()
    recorded = Events(as_side)
    ours = Events(as_side)
    node = ReplayNode(messages, replayed, offset, runner.bus, recorded)
    replaced = False
    for port in runner.ports:
        theirs = port.slot.kind == ("firmware" if replayed == "controller" else "drives")
        if theirs:
            port.node = node if not replaced else _Silent()
            replaced = True
    replay_port = next(p.port for p in runner.ports if p.node is node)

    def listen(frame, t, sender):
        if sender != replay_port:
            ours.frame(t, frame)

    runner.add_listener(listen)
    step_us = 100000
    t = 0
    while node.next_step_us() is not None:
        t += step_us
        runner.run_until(t)
    end = max(node.last_us, runner.now_us)
    runner.run_until(end)
    bound = units.DEFAULT_CYCLE_US + contract.TPDO1_DEADLINE_US
    divergences = compare(recorded, ours, bound)
    for d in divergences:
        for key in ("time_us", "recorded_time_us", "our_time_us"):
            if d.get(key) is not None:
                d[key.replace("_us", "_s")] = round(d.pop(key) / 1e6, 6)
            else:
                d.pop(key, None)
    return {
        "trace": path,
        "as": as_side,
        "frames": trace.frames,
        "frames_replayed": node.sent,
        "offset_s": round(offset / 1e6, 6),
        "end_s": round(end / 1e6, 6),
        "bound_s": bound / 1e6,
        "streams": sorted(set(recorded.streams) | set(ours.streams)),
        "divergences": divergences,
    }
