"""One side of a real-time run: the controller, or the four drives with the plant.

Both sides build the whole system with hostsim/system.py's `build_system` (the same nodes
and plant as lockstep, from the same configuration and seed) and keep their part of it:
the controller side runs the firmware's ControllerNode, the drives side the four
Cia402Drive nodes and the plant they move. The plant advances with wall time: it is brought
to each SYNC's reception instant (and the drives advance it on their own clock checks), and
the friction drift is applied there, as the lockstep runner does at each SYNC delivery
(between SYNCs the drives' own limit checks advance it every millisecond); without SYNC a
host timer brings it to the wall clock every cycle it has fallen behind.

Life of a side (`run`): start receiving; the controller side first sends NMT reset
communication to all nodes, so that drives already running boot again and announce
themselves; step at the nodes' deadlines until the duration ends or `request_stop()`
(a signal, or the word `stop` on the orchestrator's pipe); then quiesce: the drives quick
stop and brake for `settle_s` on their own clock, the controller stops sending; then
nothing is sent and frames are still received for `drain_s` (or until the orchestrator
closes the pipe), so the statistics count what the other side sent last.

Scenario events apply on the side that owns them: drive faults on the drives side,
operator resets on the controller side, at their times after the side's start.
Units: times in microseconds (nodes) or seconds (options).
"""

import gc
import time
from dataclasses import dataclass

from hostsim.realtime import ROLES
from hostsim.realtime.loop import PacedLoop
from hostsim.scenario import CLEAR_FAULT, INJECT_FAULT, OPERATOR_RESET, Scenario
from hostsim.system import RunConfig, build_system
from protocol import cia402, ids, nmt
from protocol.frame import Frame

# exohil hub lets a client in 50 ms after it joined: the controller's reset waits for that,
# or the boot-ups it answers could reach the hub before the controller hears the bus
JOIN_SETTLE_S = 0.1


@dataclass
class SideOptions:
    role: str
    duration_s: float | None = None  # None: until stopped
    settle_s: float = 0.3  # drives: braking after the quick stop, stepping on their own
    drain_s: float = 0.3  # receiving after the last send
    miss_threshold_us: int | None = None  # None: half a cycle


class Side:
    def __init__(self, bus, config: RunConfig, scenario: Scenario, options: SideOptions):
        if options.role not in ROLES:
            raise ValueError("unknown role %r: use one of %s" % (options.role, ", ".join(ROLES)))
        self.options = options
        self.role = options.role
        self.config = config
        self.scenario = scenario
        self.system = build_system(config, scenario)
        nodes = [self.system.controller] if self.role == "controller" else self.system.drives
        threshold = options.miss_threshold_us
        if threshold is None:
            threshold = config.cycle_us // 2
        self.loop = PacedLoop(bus, nodes, threshold)
        self.interrupted = False
        self.stopped_by = None  # "duration", "signal", "pipe", "bus"
        self.tracked_cycles = 0
        self.enabled_seen = [False] * len(self.system.drives)
        self.wall_s = 0.0
        if self.role == "drives":
            self.loop.on_receive.append(self._on_frame_drives)
            self.loop.at(config.cycle_us, self._follow_wall_clock)
        else:
            self.system.controller.observer = self._on_cycle
        self._schedule_events()

    # -- hooks ----------------------------------------------------------------------------
    def _on_frame_drives(self, frame: Frame, now_us: int) -> None:
        if frame.can_id != ids.SYNC:
            return
        self.system.plant.advance_to(now_us)
        for lugre, drift in self.system.friction_drifts:
            drift.apply(lugre, now_us * 1e-6)
        self._note_enabled()

    def _note_enabled(self) -> None:
        for i, drive in enumerate(self.system.drives):
            if drive.cia402_state == cia402.OPERATION_ENABLED:
                self.enabled_seen[i] = True

    def _follow_wall_clock(self, now_us: int) -> None:
        """Without SYNC (before the controller starts, after it stops) nothing else moves
        the plant: bring it to now every cycle it has fallen behind, so that it follows
        wall time and never has seconds to catch up in one go."""
        plant = self.system.plant
        cycle = self.config.cycle_us
        if plant.now_us < now_us - cycle:
            plant.advance_to(now_us)
        self._note_enabled()
        self.loop.at(now_us + cycle, self._follow_wall_clock)

    def _on_cycle(self, controller) -> None:
        if controller.tracking():
            self.tracked_cycles += 1

    def _schedule_events(self) -> None:
        for event in self.scenario.events:
            due = int(round(event.time_s * 1e6))
            if self.role == "drives" and event.action in (INJECT_FAULT, CLEAR_FAULT):
                drive = self.system.drives[event.rod]
                if event.action == INJECT_FAULT:
                    self.loop.at(due, lambda now, d=drive, c=event.code: d.inject_fault(c, now))
                else:
                    self.loop.at(due, lambda now, d=drive, c=event.code: d.clear_fault(c))
            elif self.role == "controller" and event.action == OPERATOR_RESET:
                self.loop.at(due, lambda now: self.system.controller.request_reset())

    def request_stop(self, why: str = "signal") -> None:
        """End the running phase (once: later requests do not cut the quiesce short)."""
        if self.stopped_by is not None:
            return
        self.stopped_by = why
        self.interrupted = why in ("signal", "bus")
        self.loop.request_stop()

    # -- life -----------------------------------------------------------------------------
    def run(self, ready=None, wait_for_release=None) -> dict:
        """Run the side to its end and return its result. ready() is called once the bus is
        joined; wait_for_release(drain), if given, is called after quiescing and must drain
        (drain(seconds)) until the orchestrator lets the side go."""
        loop = self.loop
        loop.start_reader()
        t0 = time.monotonic()
        try:
            if self.role == "controller":
                time.sleep(JOIN_SETTLE_S)
                self._reset_communication()
            if self.options.duration_s is not None:
                end_us = loop.now_us() + int(round(self.options.duration_s * 1e6))
                loop.at(end_us, lambda now: self.request_stop("duration"))
            if ready is not None:
                ready()
            # what was built so far is never garbage: keep it out of the collector's passes
            gc.freeze()
            loop.run()
            if loop.reader_error is not None:
                self.stopped_by = self.stopped_by or "bus"
            self._quiesce()
            if wait_for_release is not None:
                wait_for_release(loop.drain)
            loop.drain(self.options.drain_s)
        finally:
            loop.stop_reader()
            self.wall_s = time.monotonic() - t0
            if self.role == "drives":
                self.system.plant.advance_to(loop.now_us())
        return self.result()

    def _reset_communication(self) -> None:
        """NMT reset communication to all nodes; the boot-ups the controller waits for are
        those that follow it, not any that were on the bus before."""
        self.loop.ignore_before_s = time.time()
        self.loop.send([nmt.command_frame(nmt.CMD_RESET_COMMUNICATION, 0)])

    def _quiesce(self) -> None:
        loop = self.loop
        if self.role == "drives":
            now = loop.now_us()
            for drive in self.system.drives:
                drive.quick_stop(now)
            loop.at(now + int(self.options.settle_s * 1e6), lambda _now: loop.request_stop())
            loop.run()
        loop.stepping = False

    # -- result ---------------------------------------------------------------------------
    def result(self) -> dict:
        out = {
            "role": self.role,
            "wall_time_s": self.wall_s,
            "stopped_by": self.stopped_by,
            "interrupted": self.interrupted,
            "stats": self.loop.stats.summary(),
        }
        if self.loop.reader_error is not None:
            out["bus_error"] = str(self.loop.reader_error).splitlines()[0]
        if self.role == "controller":
            telemetry = self.system.controller.telemetry()
            telemetry["tracked_cycles"] = self.tracked_cycles
            out["controller"] = telemetry
        else:
            plant = self.system.plant
            drives = []
            for i, drive in enumerate(self.system.drives):
                t = drive.telemetry()
                drives.append(
                    {
                        "node_id": t["node_id"],
                        "nmt_state": t["nmt_state"],
                        "cia402_state": t["cia402_state"],
                        "power_stage": t["power_stage"],
                        "error_code": t["error_code"],
                        "fault_code": t["fault_code"],
                        "emcy_sent": t["emcy_sent"],
                        "sync_count": t["sync_count"],
                        "was_enabled": self.enabled_seen[i],
                        "rod_length_mm": plant.rod_length_m(i) * 1e3,
                    }
                )
            out["drives"] = drives
            out["plant_time_s"] = plant.now_us / 1e6
        return out
