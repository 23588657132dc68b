"""Lockstep CAN bus: a discrete-event model of one classic CAN segment in integer microseconds.

- Each attached node has a transmit queue that behaves like a controller with several
  mailboxes: its lowest identifier is offered first (FIFO among equal identifiers).
- When the bus is idle, the queued frames of all nodes arbitrate: the lowest identifier
  wins (ties between nodes, which real CAN forbids, go to the earlier-attached node).
- A frame occupies the bus for its exact bit count at the configured bitrate, stuff bits
  included (protocol/busload.py builds the real bit stream with its CRC-15). It is
  delivered to every other node at the end of its EOF; the bus is free again after the
  3-bit intermission. Durations are rounded up to whole microseconds (exact at 1 Mbit/s,
  500, 250 and 125 kbit/s).
- What happens to a delivered frame beyond the nodes (logs, mirrors, recorders) is the
  runner's business: `deliver_due` hands it back.

Errors (host-side fault injection, hostsim/faults/, drives them; a bus without faults never
takes these paths):
- A corrupted frame (`corrupt_filter(port, frame) -> bool`, asked as each transmission
  starts) occupies the bus to its EOF, as a frame whose CRC check fails, is delivered to
  nobody (`deliver_due` returns None) and is followed by an error frame
  (ERROR_FRAME_BITS + intermission); its sender retransmits it automatically, as a CAN
  controller does, from its transmit queue.
- `error_burst(now_us, end_us)`: error frames occupy the bus until end_us; a frame on the
  bus when it starts is destroyed (and retransmitted), each error frame is counted.
- Error counters, simply (CAN 2.0 fault confinement, without the special cases): the
  sender of a destroyed frame TEC += 8, every other node REC += 1 per error frame (at most
  255); a frame sent TEC -= 1, one received REC -= 1. TEC or REC >= 128: error passive
  (counted, with no other effect here); TEC > 255: bus off, the node's queued frames are
  discarded and so is what it queues until it rejoins, and it receives nothing. It rejoins
  with both counters 0 after 128 x 11 recessive bits (RECOVERY_BITS, 1.408 ms at
  1 Mbit/s). `force_bus_off(port)` puts a node off the bus until `release(port, now_us)`
  starts that recovery.

The model has no wall clock and no randomness: what happens is fixed by what the nodes
queue and when (and by the fault hooks, which own their randomness). Remote and extended
frames are timed like any other; CAN FD frames are not modelled by this classic bus and are
refused.
"""

import heapq

from protocol.busload import INTERMISSION_BITS, frame_bits_to_eof
from protocol.frame import Frame

ERROR_FRAME_BITS = 20  # error flag 6, superposed flags up to 6, delimiter 8
RECOVERY_BITS = 128 * 11  # bus-off recovery: 128 occurrences of 11 recessive bits
ERROR_PASSIVE = 128
BUS_OFF_TEC = 256


class BusStats:
    def __init__(self) -> None:
        self.frames = 0
        self.busy_bits = 0
        self.frames_by_id: dict[int, int] = {}
        self.max_queue_depth = 0
        self.corrupted_frames = 0  # destroyed on the bus: delivered to nobody
        self.error_frames = 0
        self.bus_off_events = 0
        self.discarded_frames = 0  # queued by a node that was bus off

    def load_fraction(self, elapsed_us: int, bitrate: int) -> float:
        if elapsed_us <= 0:
            return 0.0
        return self.busy_bits / (elapsed_us * 1e-6 * bitrate)


class LockstepBus:
    def __init__(self, bitrate: int = 1_000_000):
        if bitrate <= 0:
            raise ValueError("bitrate must be positive")
        self.bitrate = bitrate
        self.port_names: list[str] = []
        self._queues: list[list[tuple[int, int, Frame]]] = []
        self._seq = 0
        self._current: tuple[int, Frame, int] | None = None  # (port, frame, bits)
        self._deliver_at_us: int | None = None
        self._idle_at_us = 0
        self._corrupt = False  # the frame on the bus is destroyed at its EOF
        self.stats = BusStats()
        self.corrupt_filter = None  # callable(port, frame) -> True to corrupt this attempt
        self.tec: list[int] = []
        self.rec: list[int] = []
        self.bus_off: list[bool] = []
        self._recover_at: dict[int, int | None] = {}  # port -> rejoin time (None: held off)
        self._rec_any = False

    def attach(self, name: str) -> int:
        """Register a node; returns its port number."""
        self.port_names.append(name)
        self._queues.append([])
        self.tec.append(0)
        self.rec.append(0)
        self.bus_off.append(False)
        return len(self._queues) - 1

    # -- errors ----------------------------------------------------------------------------
    def error_state(self, port: int) -> str:
        if self.bus_off[port]:
            return "bus-off"
        if self.tec[port] >= ERROR_PASSIVE or self.rec[port] >= ERROR_PASSIVE:
            return "error-passive"
        return "error-active"

    def flush(self, port: int) -> None:
        """Discard a node's queued frames (it lost power)."""
        self.stats.discarded_frames += len(self._queues[port])
        self._queues[port].clear()

    def force_bus_off(self, port: int) -> None:
        """Put a node off the bus and keep it off until release()."""
        self._go_bus_off(port)
        self._recover_at[port] = None

    def release(self, port: int, now_us: int) -> None:
        """Start a held-off node's recovery: it rejoins RECOVERY_BITS later."""
        if self.bus_off[port]:
            self._recover_at[port] = now_us + self.bits_to_us(RECOVERY_BITS)

    def _go_bus_off(self, port: int) -> None:
        if not self.bus_off[port]:
            self.stats.bus_off_events += 1
        self.bus_off[port] = True
        self.tec[port] = BUS_OFF_TEC
        self.stats.discarded_frames += len(self._queues[port])
        self._queues[port].clear()

    def _recover(self, now_us: int) -> None:
        for port, at in list(self._recover_at.items()):
            if at is not None and at <= now_us:
                del self._recover_at[port]
                self.bus_off[port] = False
                self.tec[port] = 0
                self.rec[port] = 0

    def _recovery_due_us(self) -> int | None:
        due = None
        for at in self._recover_at.values():
            if at is not None and (due is None or at < due):
                due = at
        return due

    def _count_error_frame(self, sender: int) -> None:
        self.stats.error_frames += 1
        for port in range(len(self.rec)):
            if port != sender and not self.bus_off[port] and self.rec[port] < 255:
                self.rec[port] += 1
                self._rec_any = True

    def error_burst(self, now_us: int, end_us: int) -> None:
        """Error frames on the bus from now_us to end_us: nothing gets through meanwhile."""
        frame_us = self.bits_to_us(ERROR_FRAME_BITS + INTERMISSION_BITS)
        n = max(1, -(-(end_us - now_us) // frame_us))
        if self._current is not None and not self._corrupt:
            self._corrupt = True  # the frame on the bus is destroyed by the first flag
            self._deliver_at_us = now_us
            n -= 1
        for _ in range(n):
            self._count_error_frame(-1)
        self._idle_at_us = max(self._idle_at_us, end_us)

    def bits_to_us(self, bits: int) -> int:
        return -(-bits * 1_000_000 // self.bitrate)

    def queue(self, port: int, frame: Frame) -> None:
        if frame.is_fd:
            raise ValueError("the lockstep bus models classic CAN only; CAN FD frame refused")
        if self.bus_off[port]:
            self.stats.discarded_frames += 1
            return
        heapq.heappush(self._queues[port], (frame.can_id, self._seq, frame))
        self._seq += 1
        depth = len(self._queues[port])
        if depth > self.stats.max_queue_depth:
            self.stats.max_queue_depth = depth

    def next_event_us(self) -> int | None:
        """Time of the next thing the bus itself will do: a delivery or becoming idle."""
        if self._deliver_at_us is not None:
            return self._deliver_at_us
        t = None
        if any(self._queues) and self._idle_at_us is not None:
            t = self._idle_at_us
        if self._recover_at:
            due = self._recovery_due_us()
            if due is not None and (t is None or due < t):
                t = due
        return t

    def receives(self, port: int) -> bool:
        """False while the node is bus off: it hears nothing."""
        return not self.bus_off[port]

    def deliver_due(self, now_us: int) -> tuple[int, Frame] | None:
        """Complete the frame on the bus if its EOF ends at now_us: (sender port, frame)."""
        if self._deliver_at_us is None or self._deliver_at_us > now_us:
            return None
        port, frame, bits = self._current
        self._current = None
        self._deliver_at_us = None
        if self._corrupt:
            self._destroyed(port, frame, now_us)
            return None
        if self.tec[port]:
            self.tec[port] -= 1
        if self._rec_any:
            self._received(port)
        self.stats.frames += 1
        self.stats.busy_bits += bits
        self.stats.frames_by_id[frame.can_id] = self.stats.frames_by_id.get(frame.can_id, 0) + 1
        return port, frame

    def _destroyed(self, port: int, frame: Frame, now_us: int) -> None:
        """The frame failed (CRC error or an error frame): error frame, counters, retry."""
        self._corrupt = False
        self.stats.corrupted_frames += 1
        self._count_error_frame(port)
        self._idle_at_us = max(
            self._idle_at_us, now_us + self.bits_to_us(ERROR_FRAME_BITS + INTERMISSION_BITS)
        )
        self.tec[port] += 8
        if self.tec[port] >= BUS_OFF_TEC:
            self._go_bus_off(port)
            self._recover_at[port] = now_us + self.bits_to_us(RECOVERY_BITS)
        else:  # automatic retransmission: the frame goes back to the head of its queue
            heapq.heappush(self._queues[port], (frame.can_id, -1 - self._seq, frame))
            self._seq += 1

    def _received(self, sender: int) -> None:
        any_left = False
        for port in range(len(self.rec)):
            if port != sender and self.rec[port]:
                self.rec[port] -= 1
                any_left = any_left or self.rec[port] > 0
        self._rec_any = any_left

    def start_if_idle(self, now_us: int) -> bool:
        """Arbitrate among queued frames if the bus is free at now_us; True if one started."""
        if self._recover_at:
            self._recover(now_us)
        if self._current is not None or now_us < self._idle_at_us:
            return False
        best_port = -1
        best_id = 0
        for port, q in enumerate(self._queues):
            if q and (best_port < 0 or q[0][0] < best_id):
                best_port = port
                best_id = q[0][0]
        if best_port < 0:
            return False
        _, _, frame = heapq.heappop(self._queues[best_port])
        to_eof = frame_bits_to_eof(
            frame.can_id, frame.data, frame.is_extended, frame.is_remote, frame.dlc
        )
        bits = to_eof + INTERMISSION_BITS
        self._current = (best_port, frame, bits)
        if self.corrupt_filter is not None and self.corrupt_filter(best_port, frame):
            self._corrupt = True
        self._deliver_at_us = now_us + self.bits_to_us(to_eof)
        self._idle_at_us = now_us + self.bits_to_us(bits)
        return True
