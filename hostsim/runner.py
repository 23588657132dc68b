"""Lockstep runner: the controller, four drives, the plant and the bus in virtual time.

The system (nodes and plant) comes from hostsim/system.py's `build_system`, as for the
real-time runner; this module adds the bus, virtual time and the probes (hostsim/recorder.py).
No node is special: each slot says which cost account it belongs to, and controllers report
their cycles through their `observer` hook.

Deterministic: virtual time is integer microseconds, the bus is the discrete-event model of
hostsim/bus.py, and the only randomness (processing times, load-cell noise, friction drift)
comes from numpy generators of named streams of the run's seed. The same seed gives the
same run, frame for frame, and the same bytes in the log.

Event loop, at each instant t (the earliest of: the bus's next delivery or idle time, a
delayed frame becoming ready, a node's timer):
  1. the frame whose EOF ends at t is delivered to every other node (and the listeners);
  2. frames whose processing time has elapsed enter their node's transmit queue;
  3. nodes that got work from a reception, or whose timer is due, step; what a node sends in
     answer to a reception leaves after its processing time (a host model of its CPU:
     drives answer SYNC after `drive_response_us`, the controller computes for
     `controller_compute_us`), what it sends from a timer leaves at once;
  4. if the bus is idle, the queued frames arbitrate.

Fault injection (RunConfig.faults, hostsim/faults/): the injector's starts, ends and plant
samples are events of this loop too (applied first at their instant); every frame a node
queues passes its `transmit` rules; a port it unpowers (drive power loss, controller crash)
neither receives, nor steps, nor sends; a port it holds (controller overrun) receives but
does not step until the hold ends; a bus-off port receives nothing. Without faults none of
this runs, and a run with faults is the same as without up to its first injection.

Cost accounting, when asked for (`account_costs=True`: clocks around each call), splits
the wall time per cycle into firmware, drives, plant, bus, listeners (logging) and the
runner; an ordinary run reads no clock inside its loop (`exohil bench` gives the split).
"""

import heapq
import math
import time
from dataclasses import dataclass

import numpy as np

from hostsim.bus import LockstepBus
from hostsim.faults.injector import FaultInjector, parse_specs
from hostsim.recorder import Fault, Recorder
from hostsim.scenario import CLEAR_FAULT, INJECT_FAULT, OPERATOR_RESET, Event, Scenario
from hostsim.system import FRICTIONS, PLANTS, RunConfig, build_system
from protocol import ids

__all__ = ["FRICTIONS", "PLANTS", "Fault", "LockstepRunner", "RunConfig", "RunResult"]


class _Port:
    """A system slot attached to the lockstep bus."""

    __slots__ = ("node", "port", "slot", "kind")

    def __init__(self, slot, port):
        self.slot = slot
        self.node = slot.node
        self.port = port
        self.kind = slot.kind


@dataclass
class RunResult:
    scenario: str
    seed: int
    sim_time_us: int
    wall_time_s: float
    interrupted: bool
    cycles: int
    rods: list[dict]
    bus: dict
    faults: list[dict]
    controller_phase: str
    cost_us_per_cycle: dict
    plant: str
    friction: str
    platform: dict | None
    reference_posture: dict | None
    controller: dict | None = None
    injected: list[dict] | None = None  # one object per fault spec (hostsim/faults/outcome.py)

    def as_dict(self) -> dict:
        sim_s = self.sim_time_us / 1e6
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "sim_time_s": sim_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": sim_s / self.wall_time_s if self.wall_time_s > 0 else None,
            "interrupted": self.interrupted,
            "cycles": self.cycles,
            "controller_phase": self.controller_phase,
            "rods": self.rods,
            "bus": self.bus,
            "faults": self.faults,
            "cost_us_per_cycle": self.cost_us_per_cycle,
            "plant": self.plant,
            "friction": self.friction,
            "platform": self.platform,
            "reference_posture": self.reference_posture,
            "controller": self.controller,
            "injected": self.injected or [],
        }


class _CostClock:
    """Cost accounting, only when asked for (`account_costs`): wraps the loop's callables
    in perf_counter_ns clocks, each adding to its account. The plant also advances from
    inside the drives (they bring it to the instant they sample): that time goes to the
    plant and is taken off the node that asked."""

    __slots__ = ("cost", "nested")

    def __init__(self, cost: dict):
        self.cost = cost
        self.nested = 0

    def wrap(self, fn, account: str):
        perf = time.perf_counter_ns
        cost = self.cost

        def timed(*args):
            nested0 = self.nested
            t0 = perf()
            out = fn(*args)
            dt = perf() - t0
            inner = self.nested - nested0
            cost[account] += dt - inner
            self.nested = nested0 + dt
            return out

        return timed

    def wrap_plant(self, plant) -> None:
        advance = plant.__dict__.get("_untimed_advance_to") or plant.advance_to
        plant._untimed_advance_to = advance
        plant.advance_to = self.wrap(advance, "plant")


class LockstepRunner:
    """The lockstep run. `account_costs=True` splits the wall time per cycle into
    firmware, drives, plant, bus, listeners (logging) and the runner's own share
    (`cost_us_per_cycle`), at the price of two clock reads around every call it times
    (about 5 % more time); without it only the total is given."""

    def __init__(
        self, scenario: Scenario, config: RunConfig | None = None, *, account_costs: bool = False
    ):
        self.account_costs = account_costs
        self.scenario = scenario
        self.config = config or RunConfig()
        cfg = self.config
        self.system = build_system(cfg, scenario)
        self.bus = LockstepBus(cfg.bitrate)
        self.ports = [_Port(slot, self.bus.attach(slot.node.name)) for slot in self.system.slots]
        n_cycles = int(cfg.duration_s * 1e6) // cfg.cycle_us
        self.recorder = Recorder(self.plant, n_cycles)
        self.listeners = []
        self.control_probes = []
        self.add_probe(self.recorder)
        for p in self.ports:
            if hasattr(p.node, "observer"):
                p.node.observer = self._on_control
        self.now_us = 0
        self._pending: list[tuple[int, int, int, object, bool]] = []
        self._seq = 0
        self._unpowered: set[int] = set()
        self._held: dict[int, int] = {}  # port -> time its steps may resume
        specs = parse_specs(cfg.faults)
        self.faults = FaultInjector(specs, self) if specs else None
        if self.faults is not None:
            self.add_probe(self.faults)
        self.cost_ns = {"firmware": 0, "drives": 0, "plant": 0, "bus": 0, "listeners": 0}
        self.stop_requested = False

    @property
    def controller(self):
        return self.system.controller

    @property
    def drives(self) -> list:
        return self.system.drives

    @property
    def plant(self):
        return self.system.plant

    def add_probe(self, probe) -> None:
        """Attach a probe (hostsim/recorder.py): its on_frame and on_control, if it has them."""
        if hasattr(probe, "on_frame"):
            self.listeners.append(probe.on_frame)
        if hasattr(probe, "on_control"):
            self.control_probes.append(probe.on_control)

    def _on_control(self, node) -> None:
        for probe in self.control_probes:
            probe(node)

    def add_listener(self, listener) -> None:
        """Every delivered frame also goes to listener(frame, now_us, sender_port)."""
        self.listeners.append(listener)

    def inject(self, spec) -> None:
        """Add a fault spec (text or FaultSpec) starting at or after now, while running."""
        if self.faults is None:
            self.faults = FaultInjector((), self)
            self.add_probe(self.faults)
        self.faults.add(spec)

    # -- fault injection's hooks (hostsim/faults/injector.py) ----------------------------
    def unpower(self, port: int) -> None:
        """The node at port goes dark: it no longer receives, steps or sends."""
        self._unpowered.add(port)
        self.bus.flush(port)

    def power(self, port: int) -> None:
        self._unpowered.discard(port)

    def hold(self, port: int, until_us: int) -> None:
        """The node at port receives but does not step before until_us."""
        self._held[port] = max(until_us, self._held.get(port, until_us))

    def _gate(self, port: int, due):
        """A node's next step as the faults allow it."""
        if port in self._unpowered:
            return None
        held = self._held.get(port)
        return due if held is None else held

    def _transmit(self, port: int, frame, t: int) -> None:
        """A frame enters port's transmit queue through the fault rules."""
        if port in self._unpowered:
            return
        for delay, out in self.faults.transmit(port, frame, t):
            if delay:
                heapq.heappush(self._pending, (t + delay, self._seq, port, out, True))
                self._seq += 1
            else:
                self.bus.queue(port, out)

    # -- the event loop ---------------------------------------------------------------
    def _callables(self):
        """Each port's (step, receive) and the bus's and plant's entry points, looked up
        now (tests and probes may replace a node's methods after construction), wrapped in
        clocks when the run accounts its costs."""
        steps = [p.node.step for p in self.ports]
        receives = [p.node.receive for p in self.ports]
        deliver, start = self.bus.deliver_due, self.bus.start_if_idle
        listeners = list(self.listeners)
        if self.account_costs:
            clock = _CostClock(self.cost_ns)
            steps = [clock.wrap(f, p.kind) for f, p in zip(steps, self.ports, strict=True)]
            receives = [clock.wrap(f, p.kind) for f, p in zip(receives, self.ports, strict=True)]
            deliver, start = clock.wrap(deliver, "bus"), clock.wrap(start, "bus")
            listeners = [clock.wrap(f, "listeners") for f in listeners]
            clock.wrap_plant(self.plant)
        return steps, receives, deliver, start, listeners

    def _gated_dues(self, dues: list) -> None:
        """Every node's next step as the faults allow it (the fault path asks every node at
        every event, since an injection may move any node's timer)."""
        for i, p in enumerate(self.ports):
            dues[i] = self._gate(p.port, p.node.next_step_us())

    def run_until(self, end_us: int) -> None:
        """Advance virtual time to end_us, processing every event up to and including it.

        Without faults a node's next step time only moves when it receives or steps (or
        between calls, when the host applies an event), so the loop keeps each node's due
        time and asks the node again only after it received or stepped. A node with an
        `rx_ids` set (the drives) is handed only the classic standard frames whose
        identifier is in it, and every other kind of frame: an acceptance filter."""
        steps, receives, deliver, start_if_idle, listeners = self._callables()
        bus = self.bus
        plant = self.plant
        pending = self._pending
        friction_drifts = self.system.friction_drifts
        ports = self.ports
        n_ports = len(ports)
        port_ids = [p.port for p in ports]
        slots = [p.slot for p in ports]
        nodes = [p.node for p in ports]
        has_rx_ids = [hasattr(node, "rx_ids") for node in nodes]
        faults = self.faults
        dues = [node.next_step_us() for node in nodes]
        same_instant = 0
        now = self.now_us
        sync_id = ids.SYNC
        touched = [False] * n_ports
        while True:
            # the earliest event: the bus, a delayed frame, the injector, a node's timer
            t = bus.next_event_us()
            if pending and (t is None or pending[0][0] < t):
                t = pending[0][0]
            if faults is not None:
                if faults.due_us is not None and (t is None or faults.due_us < t):
                    t = faults.due_us
                self._gated_dues(dues)
            for due in dues:
                if due is not None and (t is None or due < t):
                    t = due
            if t is None or t > end_us:
                break
            if t <= now:
                t = now
                same_instant += 1
                if same_instant > 10000:
                    raise RuntimeError("event loop stuck at t=%d us" % t)
            else:
                same_instant = 0
            self.now_us = now = t
            gated = False
            if faults is not None:
                if faults.due_us is not None and faults.due_us <= t:
                    faults.on_time(t)
                held = self._held
                for port in [port for port, until in held.items() if until <= t]:
                    del held[port]
                gated = bool(self._unpowered or held)
            delivered = deliver(t)
            any_touched = False
            if delivered is not None:
                sender, frame = delivered
                if frame.can_id == sync_id:
                    # the drives latch feedback at the SYNC: bring the plant to it first
                    plant.advance_to(t)
                    for lugre, drift in friction_drifts:
                        drift.apply(lugre, t * 1e-6)
                for listener in listeners:
                    listener(frame, t, sender)
                can_id = frame.can_id
                classic = not (frame.is_extended or frame.is_remote or frame.is_fd)
                for i in range(n_ports):
                    port = port_ids[i]
                    if port == sender:
                        continue
                    if classic and has_rx_ids[i] and can_id not in nodes[i].rx_ids:
                        continue  # the node's acceptance filter: receive() would ignore it
                    if faults is not None and (port in self._unpowered or not bus.receives(port)):
                        continue
                    if receives[i](frame, t):
                        touched[i] = any_touched = True
                        dues[i] = nodes[i].next_step_us()
            while pending and pending[0][0] <= t:
                _, _, port, frame, filtered = heapq.heappop(pending)
                if faults is None:
                    bus.queue(port, frame)
                elif port in self._unpowered:
                    continue
                elif filtered:  # delayed by a fault rule: the rules had their say
                    bus.queue(port, frame)
                else:
                    self._transmit(port, frame, t)
            for i in range(n_ports):
                responding = False
                if any_touched and touched[i]:
                    responding = True
                    touched[i] = False
                due = dues[i]
                if not (responding or (due is not None and due <= t)):
                    continue
                if gated and (port_ids[i] in self._unpowered or port_ids[i] in self._held):
                    continue
                frames = steps[i](t)
                dues[i] = nodes[i].next_step_us()
                if not frames:
                    continue
                port = port_ids[i]
                delay = slots[i].response_delay_us() if responding else 0
                for frame in frames:
                    if delay:
                        heapq.heappush(pending, (t + delay, self._seq, port, frame, False))
                        self._seq += 1
                    elif faults is None:
                        bus.queue(port, frame)
                    else:
                        self._transmit(port, frame, t)
            start_if_idle(t)
        plant.advance_to(end_us)
        self.now_us = max(self.now_us, end_us)

    def request_stop(self) -> None:
        """Ask a running `run()` to stop at the next 0.1 s of virtual time (signal-safe)."""
        self.stop_requested = True

    def run(self, progress=None) -> "RunResult":
        """Run the configured duration. progress(sim_us_done) is called every 0.1 s of
        virtual time. `request_stop()` (the CLI calls it on SIGINT/SIGTERM) or a
        KeyboardInterrupt ends the run early; the result says so and holds what ran."""
        end_us = int(round(self.config.duration_s * 1e6))
        chunk_us = 100_000
        events = sorted(self.scenario.events, key=lambda e: e.time_s)
        event_us = [int(round(e.time_s * 1e6)) for e in events]
        next_event = 0
        interrupted = False
        wall0 = time.perf_counter()
        try:
            t = self.now_us
            while t < end_us:
                if self.stop_requested:
                    interrupted = True
                    break
                t = min(end_us, t + chunk_us)
                if next_event < len(events) and event_us[next_event] <= t:
                    t = event_us[next_event]
                self.run_until(t)
                while next_event < len(events) and event_us[next_event] <= t:
                    self.apply_event(events[next_event], t)
                    next_event += 1
                if progress is not None:
                    progress(t)
        except KeyboardInterrupt:
            interrupted = True
        wall = time.perf_counter() - wall0
        return self.result(wall, interrupted)

    def apply_event(self, event: Event, now_us: int) -> None:
        """Apply a scenario event at now_us (the host side: fault injection, operator)."""
        if event.action == INJECT_FAULT:
            self.drives[event.rod].inject_fault(event.code, now_us)
        elif event.action == CLEAR_FAULT:
            self.drives[event.rod].clear_fault(event.code)
        elif event.action == OPERATOR_RESET:
            self.controller.request_reset()
        else:
            raise ValueError("unknown scenario action %r" % event.action)

    # -- results -----------------------------------------------------------------------
    def result(self, wall_time_s: float, interrupted: bool = False) -> "RunResult":
        rec = self.recorder
        controller = self.controller.telemetry()
        n = min(rec.n_sync, controller["sync_cycles"])
        err_mm = rec.rod_errors_mm(n)
        rods = []
        for rod in range(4):
            truth = self.plant.truth(rod)
            e = err_mm[:, rod] if len(err_mm) else np.zeros(0)
            rods.append(
                {
                    "rod": rod + 1,
                    "rms_error_mm": float(np.sqrt(np.mean(e**2))) if len(e) else None,
                    "max_error_mm": float(np.max(np.abs(e))) if len(e) else None,
                    "peak_torque_mNm": truth["peak_torque_mNm"],
                    "min_length_mm": truth["min_length_mm"],
                    "max_length_mm": truth["max_length_mm"],
                    "peak_force_N": truth["peak_force_N"],
                }
            )
        periods = np.diff(rec.sync_us[: rec.n_sync])
        stats = self.bus.stats
        bus = {
            "bitrate": self.bus.bitrate,
            "frames": stats.frames,
            "load_pct": 100.0 * stats.load_fraction(self.now_us, self.bus.bitrate),
            "sync_period_us_min": int(periods.min()) if len(periods) else None,
            "sync_period_us_max": int(periods.max()) if len(periods) else None,
            "max_queue_depth": stats.max_queue_depth,
            "rejected_frames": controller["rejected_frames"]
            + sum(d.telemetry()["rejected_frames"] for d in self.drives),
            "corrupted_frames": stats.corrupted_frames,
            "error_frames": stats.error_frames,
            "bus_off_events": stats.bus_off_events,
            "discarded_frames": stats.discarded_frames,
        }
        platform = None
        if hasattr(self.plant, "platform_truth"):
            truth = self.plant.platform_truth()
            platform = {
                "min_posture_deg": list(truth["min_posture_deg"]),
                "max_posture_deg": list(truth["max_posture_deg"]),
                "peak_internal_force_N": truth["peak_internal_force_N"],
            }
            post_err = rec.posture_errors_rad(n)
            if len(post_err):
                platform["posture_error_deg"] = {
                    "max": math.degrees(float(np.max(post_err))),
                    "rms": math.degrees(float(np.sqrt(np.mean(post_err**2)))),
                }
            else:
                platform["posture_error_deg"] = None
        faults = [f.as_dict() for f in rec.faults]
        if controller["stop_reason"]:
            faults.append(
                {
                    "time_s": None,
                    "source": "controller",
                    "code": None,
                    "text": controller["stop_reason"],
                }
            )
        cycles = max(1, rec.n_sync)
        cost = {"total": wall_time_s * 1e6 / cycles}
        if self.account_costs:
            cost.update((k, v / 1e3 / cycles) for k, v in self.cost_ns.items())
            cost["runner"] = cost["total"] - sum(v for k, v in cost.items() if k != "total")
        return RunResult(
            scenario=self.scenario.name,
            seed=self.config.seed,
            sim_time_us=self.now_us,
            wall_time_s=wall_time_s,
            interrupted=interrupted,
            cycles=rec.n_sync,
            rods=rods,
            bus=bus,
            faults=faults,
            controller_phase=controller["phase"],
            cost_us_per_cycle=cost,
            plant=self.config.plant,
            friction=self.config.friction,
            platform=platform,
            reference_posture=rec.reference_posture_deg(n),
            controller=controller,
            injected=self.faults.results() if self.faults is not None else [],
        )
