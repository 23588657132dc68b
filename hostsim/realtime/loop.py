"""The paced loop: exohil nodes on a python-can bus, stepped at absolute wall-clock deadlines.

The same nodes that run in lockstep (protocol/node.py) run here against any python-can bus.
Time is integer microseconds since the loop's origin `t0_ns` (time.monotonic_ns). The loop
never polls: it sleeps until the earliest node deadline, an absolute instant, or until a
frame arrives, whichever comes first (a reader thread hands received frames over through a
queue; the wait is the queue's, bounded by the time left to the deadline, which is computed
afresh from the absolute deadline at every wake, so lateness never accumulates).

A node due at `due_us` that is stepped more than `miss_threshold_us` after it is counted as
a deadline miss. Frames one node sends are also delivered to the loop's other nodes, as a
real bus would. `hooks` see every frame (received or sent) for statistics and logs.

`RealtimeNodeRunner` runs a loop in a thread (for tests and in-process clients such as
python-canopen on a `virtual` bus).
"""

import queue
import sys
import threading
import time

import can

from hostsim.canio import from_message, message
from hostsim.realtime.stats import SideStats
from protocol.frame import Frame

_STOP = object()


def wall_message(frame: Frame) -> can.Message:
    return message(frame, time.time())


class PacedLoop:
    def __init__(self, bus: can.BusABC, nodes, miss_threshold_us: int = 1000, stats=None):
        self.bus = bus
        self.nodes = list(nodes)
        self.miss_threshold_us = miss_threshold_us
        self.stats = stats or SideStats()
        self.t0_ns = time.monotonic_ns()
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.timers: list[tuple[int, object]] = []  # (due_us, callable(now_us)), sorted
        self.on_receive = []  # callable(frame, now_us) before the nodes see a frame
        self.taps = []  # callable(can.Message) of every frame sent or received (logs)
        self.stepping = True  # False: nodes receive but neither step nor send (quiesced)
        # frames stamped (by the bus, wall clock) before this are counted but not delivered:
        # what was on the bus before a reset must not count after it
        self.ignore_before_s = 0.0
        self._stop_requested = False
        self._reading = True
        self._reader: threading.Thread | None = None
        self.reader_error: BaseException | None = None

    def now_us(self) -> int:
        return (time.monotonic_ns() - self.t0_ns) // 1000

    def at(self, due_us: int, action) -> None:
        """Call action(now_us) at due_us (a host timer: scenario events, the end)."""
        self.timers.append((due_us, action))
        self.timers.sort(key=lambda item: item[0])

    def send(self, frames) -> None:
        """Send frames from the host (not from a node): every node of the loop hears them."""
        self._send(None, frames, self.now_us())

    def request_stop(self) -> None:
        """End run() at its next wake (safe from a signal handler and from other threads)."""
        self._stop_requested = True
        self.inbox.put(_STOP)

    # -- receiving ----------------------------------------------------------------------
    def start_reader(self) -> None:
        self._reader = threading.Thread(target=self._read, name="exohil-rx", daemon=True)
        self._reader.start()

    def stop_reader(self, timeout_s: float = 2.0) -> None:
        self._reading = False
        if self._reader is not None:
            self._reader.join(timeout_s)

    def _read(self) -> None:
        recv = self.bus.recv
        put = self.inbox.put
        try:
            while self._reading:
                msg = recv(0.05)  # the wake-up to notice stop_reader, not a pacing interval
                if msg is not None:
                    put((time.monotonic_ns(), msg))
        except BaseException as exc:  # the bus went away: stop the loop, say why
            self.reader_error = exc
            self.request_stop()

    def drain(self, seconds: float) -> None:
        """Keep receiving (nodes see the frames, nothing steps) for `seconds`."""
        was = self.stepping
        self.stepping = False
        end_ns = time.monotonic_ns() + int(seconds * 1e9)
        while True:
            left = end_ns - time.monotonic_ns()
            if left <= 0:
                break
            try:
                item = self.inbox.get(timeout=left / 1e9)
            except queue.Empty:
                break
            if item is not _STOP:
                self._deliver(*item)
        self.stepping = was

    # -- the loop -----------------------------------------------------------------------
    def _next_due(self):
        due = self.timers[0][0] if self.timers else None
        if self.stepping:
            for node in self.nodes:
                d = node.next_step_us()
                if d is not None and (due is None or d < due):
                    due = d
        return due

    def run(self) -> None:
        """Step the nodes at their deadlines and hand them frames, until request_stop()."""
        get = self.inbox.get
        old_interval = sys.getswitchinterval()
        sys.setswitchinterval(0.0005)  # the reader thread must not hold the GIL past a deadline
        try:
            while not self._stop_requested:
                due = self._next_due()
                if due is None:
                    timeout = None
                else:
                    timeout = (self.t0_ns + due * 1000 - time.monotonic_ns()) / 1e9
                item = None
                if timeout is None or timeout > 0:
                    try:
                        item = get(timeout=timeout)
                    except queue.Empty:
                        item = None
                else:
                    try:
                        item = self.inbox.get_nowait()
                    except queue.Empty:
                        item = None
                if item is _STOP:  # the flag decides; a stale one from an earlier run is moot
                    continue
                if item is not None:
                    self._deliver(*item)
                self._step_due()
        finally:
            self._stop_requested = False  # the request is served: a later run() runs
            sys.setswitchinterval(old_interval)

    def _step_due(self) -> None:
        now = self.now_us()
        while self.timers and self.timers[0][0] <= now:
            _, action = self.timers.pop(0)
            action(now)
        if not self.stepping:
            return
        for node in self.nodes:
            due = node.next_step_us()
            if due is not None and due <= now:
                late = now - due
                missed = late > self.miss_threshold_us
                self.stats.on_deadline(late, missed, now, getattr(node, "name", ""))
                self._send(node, node.step(now), now)

    def _deliver(self, rx_ns: int, msg: can.Message) -> None:
        if msg.is_error_frame:
            self.stats.error_frames += 1
            return
        for tap in self.taps:
            tap(msg)
        if msg.timestamp < self.ignore_before_s:
            self.stats.frames_stale += 1
            return
        frame = from_message(msg)
        now = (rx_ns - self.t0_ns) // 1000
        self.stats.on_received(frame, rx_ns, msg)
        for hook in self.on_receive:
            hook(frame, now)
        now = self.now_us()
        for node in self.nodes:
            if node.receive(frame, now) and self.stepping:
                self._send(node, node.step(now), now)

    def _send(self, sender, frames, now_us: int) -> None:
        for frame in frames:
            msg = wall_message(frame)
            sent_ns = time.monotonic_ns()
            try:
                self.bus.send(msg)
            except (can.CanError, OSError) as exc:
                self.stats.on_send_error(exc)
            else:
                self.stats.on_sent(frame, sent_ns, msg)
                for tap in self.taps:
                    tap(msg)
            for node in self.nodes:
                if node is not sender and node.receive(frame, now_us) and self.stepping:
                    self._send(node, node.step(now_us), now_us)


class RealtimeNodeRunner:
    """A PacedLoop in a thread: start(), stop(), or a with-block."""

    def __init__(self, bus: can.BusABC, nodes, miss_threshold_us: int = 1000):
        self.loop = PacedLoop(bus, nodes, miss_threshold_us)
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def now_us(self) -> int:
        return self.loop.now_us()

    def start(self) -> "RealtimeNodeRunner":
        self.loop.start_reader()
        self._thread = threading.Thread(target=self._run, name="exohil-realtime", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            self.loop.run()
        except BaseException as exc:  # reported by stop(); the thread must not die silently
            self.error = exc

    def stop(self, timeout_s: float = 5.0) -> None:
        self.loop.request_stop()
        if self._thread is not None:
            self._thread.join(timeout_s)
        self.loop.stop_reader()
        if self.error is not None:
            raise RuntimeError("real-time runner failed") from self.error

    def __enter__(self) -> "RealtimeNodeRunner":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
