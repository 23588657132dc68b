"""Real-time statistics of one side (process) of a run: frames, deadlines, SYNC timing.

Times are taken with time.monotonic_ns on the side's own clock and reported in
microseconds. On the side that produces SYNC (the controller), the SYNC period is measured
between successive SYNC sends, and the SYNC-to-TPDO1 latency of each drive from a SYNC's
send to the first TPDO1 of that drive received after it (so it holds both trips through
the bus and the drive's processing). On the other side the SYNC period is measured between
receptions. A deadline is a node's next_step_us(); a step that starts more than the loop's
miss threshold after it is a deadline miss.

`combine(controller, drives)` adds what needs both sides: the frames lost each way
(frames one side sent that the other never received; exact when the two sides are the only
senders and both stopped sending before the receiver stopped listening). The drives start
first, so only what they sent after hearing the controller's first frame counts, and the
controller does not count frames stamped before its opening reset (`frames_stale`).
"""

import numpy as np

from protocol import ids

TPDO1_IDS = {ids.tpdo1_id(n): n for n in ids.DRIVE_NODE_IDS}


def distribution_us(samples) -> dict | None:
    """min, median, p99, max (us) and count of a list of microsecond samples."""
    if not samples:
        return None
    a = np.asarray(samples, dtype=np.float64)
    return {
        "count": int(a.size),
        "min": float(a.min()),
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


class SideStats:
    def __init__(self):
        self.frames_sent = 0
        self.frames_received = 0
        self.frames_stale = 0  # received but stamped before the side's reset: not delivered
        self.frames_sent_heard = 0  # sent after this side first heard the other one
        self.send_errors = 0
        self.first_send_error: str | None = None
        self.error_frames = 0
        self.steps = 0
        self.deadline_misses = 0
        self.max_lateness_us = 0
        self.first_misses: list[dict] = []  # the first ten: when, how late, which node
        self.sync_sent_ns: list[int] = []
        self.sync_received_ns: list[int] = []
        self._last_sync_ns: int | None = None
        self._answered: set[int] = set()
        self.tpdo1_latency_us: dict[int, list[float]] = {n: [] for n in ids.DRIVE_NODE_IDS}
        self._last_sync_rx_ns: int | None = None
        self.tpdo1_processing_us: dict[int, list[float]] = {n: [] for n in ids.DRIVE_NODE_IDS}

    def on_deadline(self, late_us: int, missed: bool, now_us: int = 0, what: str = "") -> None:
        self.steps += 1
        if missed:
            self.deadline_misses += 1
            if len(self.first_misses) < 10:
                self.first_misses.append({"at_s": now_us / 1e6, "late_us": late_us, "node": what})
        if late_us > self.max_lateness_us:
            self.max_lateness_us = late_us

    def on_send_error(self, exc: BaseException) -> None:
        self.send_errors += 1
        if self.first_send_error is None:
            self.first_send_error = (str(exc) or type(exc).__name__).splitlines()[0]

    def on_sent(self, frame, sent_ns: int, _msg) -> None:
        self.frames_sent += 1
        if self.frames_received:
            self.frames_sent_heard += 1
        node = TPDO1_IDS.get(frame.can_id)
        if node is not None and self._last_sync_rx_ns is not None:
            # the drives side: from the SYNC's reception to this TPDO1's send, on this host
            self.tpdo1_processing_us[node].append((sent_ns - self._last_sync_rx_ns) / 1e3)
        if frame.can_id == ids.SYNC:
            self.sync_sent_ns.append(sent_ns)
            self._last_sync_ns = sent_ns
            self._answered.clear()

    def on_received(self, frame, rx_ns: int, _msg) -> None:
        self.frames_received += 1
        can_id = frame.can_id
        if can_id == ids.SYNC:
            self.sync_received_ns.append(rx_ns)
            self._last_sync_rx_ns = rx_ns
            return
        node = TPDO1_IDS.get(can_id)
        if node is not None and self._last_sync_ns is not None and node not in self._answered:
            self._answered.add(node)
            self.tpdo1_latency_us[node].append((rx_ns - self._last_sync_ns) / 1e3)

    def summary(self) -> dict:
        sync = self.sync_sent_ns if self.sync_sent_ns else self.sync_received_ns
        periods = np.diff(np.asarray(sync, dtype=np.int64)) / 1e3 if len(sync) > 1 else []
        latency = {
            str(node): distribution_us(samples)
            for node, samples in self.tpdo1_latency_us.items()
            if samples
        }
        processing = {
            str(node): distribution_us(samples)
            for node, samples in self.tpdo1_processing_us.items()
            if samples
        }
        return {
            "sync_rx_to_tpdo1_sent_us": processing or None,
            "frames_sent": self.frames_sent,
            "frames_received": self.frames_received,
            "frames_stale": self.frames_stale,
            "frames_sent_after_first_reception": self.frames_sent_heard,
            "send_errors": self.send_errors,
            "first_send_error": self.first_send_error,
            "error_frames": self.error_frames,
            "steps": self.steps,
            "deadline_misses": self.deadline_misses,
            "max_lateness_us": self.max_lateness_us,
            "first_misses": self.first_misses,
            "sync_measured_at": "send" if self.sync_sent_ns else "reception",
            "sync_period_us": distribution_us(list(periods)),
            "sync_to_tpdo1_us": latency or None,
        }


def combine(controller: dict | None, drives: dict | None) -> dict:
    """The `realtime` object of a two-sided run from each side's summary (None: missing)."""
    out = {"controller": controller, "drives": drives}
    if controller and drives:
        c, d = controller["stats"], drives["stats"]
        to_drives = max(0, c["frames_sent"] - d["frames_received"])
        # the drives start first: what they sent before the controller's first frame (its
        # NMT reset) reached them was sent before the controller listened
        to_controller = max(0, d["frames_sent_after_first_reception"] - c["frames_received"])
        out["frames_lost"] = {
            "controller_to_drives": to_drives,
            "drives_to_controller": to_controller,
            "total": to_drives + to_controller,
        }
        out["sync_period_us"] = c["sync_period_us"]
        out["sync_to_tpdo1_us"] = c["sync_to_tpdo1_us"]
        out["deadline_misses"] = c["deadline_misses"] + d["deadline_misses"]
        out["send_errors"] = c["send_errors"] + d["send_errors"]
    else:
        out["frames_lost"] = None
    return out
