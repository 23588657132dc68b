"""The fault injector: applies a run's FaultSpecs to the lockstep runner at their times.

`FaultInjector(specs, runner)` is built by hostsim/runner.py when RunConfig.faults is not
empty; the runner asks it for its next event time (`due_us`), calls `on_time(now_us)` when
that comes, passes every frame a node queues through `transmit`, and delivers bus frames to
it as a probe (`on_frame`, for detection). It works from outside the nodes: the bus's
corruption hook, error bursts and bus-off (hostsim/bus.py), the runner's unpowered ports and
held steps, the drives' sensor hooks (hostsim/drive/sensors.py), their power stage's
polarity (hostsim/drive/power_stage.py) and the plant's external force and moment inputs.

What each kind does, at its start and at its end (`+DURATION`; without one it lasts to the
end of the run), is in hostsim/faults/kinds.py and docs/faults.md. Frame rules (drop, delay,
duplicate, heartbeat-stop, sync-loss) act as a frame enters its sender's transmit queue,
in spec order (a frame dropped by one rule meets no later rule); corruption acts as a
transmission starts. A probability below 1 draws one uniform number per matching frame
(per transmission attempt, for corruption) from the spec's own stream, "faults.<i>" of the
run's seed (i: the spec's index in RunConfig.faults), so the same seed and specs give the
same run, frame for frame.

Units: time integer microseconds; forces N, lengths mm, moments N m as in the specs.
"""

from hostsim.drive import power_stage
from hostsim.faults.outcome import REST_SPEED_M_S, SAMPLE_US, Outcome
from hostsim.faults.spec import as_spec
from protocol import emcy, emcy_names, ids, units

AXIS_VECTORS = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
FRAME_RULES = ("drop", "delay", "duplicate", "heartbeat-stop", "sync-loss")


def parse_specs(items) -> tuple:
    """RunConfig.faults (spec strings or FaultSpec objects) -> a tuple of FaultSpec."""
    if isinstance(items, str):
        items = (items,)
    return tuple(as_spec(item) for item in items or ())


def _schedule(spec, i: int) -> list:
    """The schedule's events of spec number i: (time, order, start?, index); an overrun
    (held back for its value) has no end event."""
    events = [(spec.t_us, 1, True, i)]
    if spec.end_us is not None and spec.kind not in ("overrun",):
        events.append((spec.end_us, 0, False, i))
    return events


def _event_order(event):
    return (event[0], event[1], event[3])  # starts before ends at one instant, then by spec


class _FrameRule:
    """Which frames a spec matches (sender port and/or CAN id) and what it does to them."""

    __slots__ = ("index", "action", "port", "can_id", "probability", "rng", "delay_us")

    def __init__(self, index, action, port, can_id, probability, rng, delay_us=0):
        self.index = index
        self.action = action
        self.port = port
        self.can_id = can_id
        self.probability = probability
        self.rng = rng
        self.delay_us = delay_us

    def matches(self, port: int, frame) -> bool:
        if self.port is not None and port != self.port:
            return False
        if self.can_id is not None and frame.can_id != self.can_id:
            return False
        return self.probability is None or self.rng.random() < self.probability


class FaultInjector:
    def __init__(self, specs, runner):
        from hostsim.system import RandomStreams

        self.specs = parse_specs(specs)
        self.runner = runner
        self.bus = runner.bus
        self.plant = runner.plant
        self.controller = runner.controller
        self.drives = {drive.node_id: drive for drive in runner.drives}
        self._port = {}
        for p in runner.ports:
            if p.node is runner.controller:
                self._port["controller"] = p.port
            else:
                self._port[p.node.node_id] = p.port
        streams = RandomStreams(runner.config.seed)
        self._rngs = [streams.rng("faults.%d" % i) for i in range(len(self.specs))]
        self.outcomes = [Outcome(spec) for spec in self.specs]
        self._rules: list[_FrameRule] = []
        self._corrupt_rules: list[_FrameRule] = []
        self._saved_hooks: dict[int, object] = {}
        sup = runner.controller.config.supervisor
        self.hard_min_mm = units.inc_to_rod_length_um(sup.hard_min_inc) / 1000
        self.hard_max_mm = units.inc_to_rod_length_um(sup.hard_max_inc) / 1000
        self._m_per_rad = runner.config.rod_params.screw.m_per_rad
        # the schedule: (time, order, start?, index), starts before ends at one instant
        self._events = []
        for i, spec in enumerate(self.specs):
            self._check_fits(spec)
            self._events += _schedule(spec, i)
        self._events.sort(key=_event_order)
        self._next_event = 0
        self._sample_us = None  # next plant sample, from the first injection on
        self.due_us = self._events[0][0] if self._events else None

    def add(self, spec) -> None:
        """Schedule one more fault, at or after the runner's present time (stateful tests
        inject as they go; a run given the same specs from the start is the same run)."""
        (spec,) = parse_specs([spec])
        if spec.t_us < self.runner.now_us:
            now = self.runner.now_us
            raise ValueError("fault spec %r starts before now (%d us)" % (spec.text, now))
        self._check_fits(spec)
        from hostsim.system import RandomStreams

        i = len(self.specs)
        self.specs = tuple(self.specs) + (spec,)
        self._rngs.append(RandomStreams(self.runner.config.seed).rng("faults.%d" % i))
        self.outcomes.append(Outcome(spec))
        rest = sorted(self._events[self._next_event :] + _schedule(spec, i), key=_event_order)
        self._events = self._events[: self._next_event] + rest
        self._update_due()

    def _check_fits(self, spec) -> None:
        if spec.kind == "push-trunk" and not hasattr(self.plant, "set_external_moment"):
            raise ValueError(
                "fault spec %r: push-trunk needs a plant with a trunk (--plant coupled)" % spec.text
            )

    # -- the schedule ---------------------------------------------------------------------
    def _update_due(self) -> None:
        due = self._sample_us
        if self._next_event < len(self._events):
            t = self._events[self._next_event][0]
            if due is None or t < due:
                due = t
        self.due_us = due

    def on_time(self, now_us: int) -> None:
        """Apply every start and end due at now_us, then sample the plant if due."""
        events = self._events
        while self._next_event < len(events) and events[self._next_event][0] <= now_us:
            _, _, start, i = events[self._next_event]
            self._next_event += 1
            if start:
                self._start(i, now_us)
            else:
                self._end(i, now_us)
        if self._sample_us is not None and self._sample_us <= now_us:
            self._sample(now_us)
            self._sample_us = now_us + SAMPLE_US
        self._update_due()

    # -- kinds ------------------------------------------------------------------------------
    def _start(self, i: int, now_us: int) -> None:
        spec = self.specs[i]
        kind = spec.kind
        runner = self.runner
        self.plant.advance_to(now_us)  # what changes the plant starts exactly now
        if kind in FRAME_RULES:
            self._rules.append(self._rule(i, spec))
        elif kind == "corrupt":
            self._corrupt_rules.append(self._rule(i, spec))
            self.bus.corrupt_filter = self._corrupts
        elif kind == "error-frames":
            self.bus.error_burst(now_us, spec.end_us)
        elif kind == "bus-off":
            self.bus.force_bus_off(self._port[spec.target])
        elif kind == "power-loss":
            drive = self.drives[spec.target]
            drive.stage.off()
            runner.unpower(self._port[spec.target])
        elif kind == "encoder-freeze":
            self._hook(i, self.drives[spec.target].encoder, _frozen)
        elif kind == "encoder-jump":
            drive = self.drives[spec.target]
            jump_inc = round(spec.value * 1000 * drive.inc_per_rev / units.SCREW_LEAD_UM)
            self._hook(i, drive.encoder, _offset(jump_inc))
        elif kind == "loadcell-offset":
            self._hook(i, self.drives[spec.target].load_cell, _offset(round(spec.value * 10)))
        elif kind == "loadcell-stuck":
            self._hook(i, self.drives[spec.target].load_cell, _frozen)
        elif kind == "runaway":
            self.drives[spec.target].stage.polarity = -1
        elif kind == "push":
            self.plant.set_external_force(spec.target - 1, spec.value)
        elif kind == "push-trunk":
            x, y, z = AXIS_VECTORS[spec.target]
            self.plant.set_external_moment((x * spec.value, y * spec.value, z * spec.value))
        elif kind == "overrun":
            runner.hold(self._port["controller"], now_us + spec.value)
        elif kind == "controller-crash":
            runner.unpower(self._port["controller"])
        else:  # pragma: no cover - KINDS and this table are kept in step by the tests
            raise AssertionError("no injection for kind %r" % kind)
        outcome = self.outcomes[i]
        outcome.injected(now_us, [self.plant.truth(rod) for rod in range(ids.N_RODS)])
        if self._sample_us is None:
            self._sample_us = now_us
        self._update_due()

    def _end(self, i: int, now_us: int) -> None:
        spec = self.specs[i]
        kind = spec.kind
        self.plant.advance_to(now_us)
        if kind in FRAME_RULES:
            self._rules = [r for r in self._rules if r.index != i]
        elif kind == "corrupt":
            self._corrupt_rules = [r for r in self._corrupt_rules if r.index != i]
            if not self._corrupt_rules:
                self.bus.corrupt_filter = None
        elif kind == "bus-off":
            self.bus.release(self._port[spec.target], now_us)
        elif kind == "power-loss":
            drive = self.drives[spec.target]
            self.runner.power(self._port[spec.target])
            # power is back: the drive boots as at power-on (the constructor's own path)
            drive._power_on(now_us, reset_application=True)
        elif kind in ("encoder-freeze", "encoder-jump"):
            self.drives[spec.target].encoder.fault = self._saved_hooks.pop(i)
        elif kind in ("loadcell-offset", "loadcell-stuck"):
            self.drives[spec.target].load_cell.fault = self._saved_hooks.pop(i)
        elif kind == "runaway":
            self.drives[spec.target].stage.polarity = 1
        elif kind == "push":
            self.plant.set_external_force(spec.target - 1, 0.0)
        elif kind == "push-trunk":
            self.plant.set_external_moment(None)
        # error-frames end by themselves (the bus is busy until then)

    def _hook(self, i: int, sensor, fault) -> None:
        self._saved_hooks[i] = sensor.fault
        sensor.fault = fault

    def _rule(self, i: int, spec) -> _FrameRule:
        kind = spec.kind
        rng = self._rngs[i]
        if kind == "heartbeat-stop":
            node = spec.target
            node_id = self.controller.node_id if node == "controller" else node
            return _FrameRule(i, "drop", self._port[node], ids.heartbeat_id(node_id), None, rng)
        if kind == "sync-loss":
            return _FrameRule(i, "drop", None, ids.SYNC, None, rng)
        port = self._port[spec.node] if spec.node is not None else None
        if kind == "delay":
            return _FrameRule(i, "delay", port, spec.can_id, None, rng, spec.value)
        return _FrameRule(i, kind, port, spec.can_id, spec.value, rng)

    # -- frames -----------------------------------------------------------------------------
    def transmit(self, port: int, frame, now_us: int) -> list:
        """What the active rules make of a frame entering port's transmit queue at now_us:
        a list of (delay_us, frame), empty if dropped."""
        out = [(0, frame)]
        for rule in self._rules:
            if not out:
                break
            if not rule.matches(port, frame):
                continue
            if rule.action == "drop":
                out = []
            elif rule.action == "delay":
                out = [(d + rule.delay_us, f) for d, f in out]
            else:  # duplicate
                out = out + out
        return out

    def _corrupts(self, port: int, frame) -> bool:
        # every active rule draws for this attempt, so the streams do not depend on order
        hits = [rule.matches(port, frame) for rule in self._corrupt_rules]
        return any(hits)

    def on_frame(self, frame, now_us: int, sender: int) -> None:
        """Detection: the first EMCY (code != 0) on the bus at or after each injection."""
        if not ids.EMCY_BASE < frame.can_id <= ids.EMCY_BASE + 0x7F:
            return
        waiting = [o for o in self.outcomes if o.t_inject_us is not None and o.t_detect_us is None]
        if not waiting:
            return
        parsed = emcy.parse_emcy(frame)
        if parsed is None or parsed[0] == emcy.NO_ERROR:
            return
        code = parsed[0]
        node = frame.can_id - ids.EMCY_BASE
        category = None
        if node == self.controller.node_id:
            telemetry = self.controller.telemetry()
            by = "controller: %s" % (telemetry["stop_reason"] or "EMCY 0x%04X" % code)
            category = telemetry.get("stop_category")
        else:
            name = emcy_names.CODE_NAMES.get(code, "EMCY 0x%04X" % code)
            by = "%s %d: %s" % ("drive" if node in self.drives else "node", node, name)
        for outcome in waiting:
            outcome.detect(now_us, by, code, category)

    # -- the plant's truth ------------------------------------------------------------------
    def _sample(self, now_us: int) -> None:
        plant = self.plant
        plant.advance_to(now_us)
        safe = True
        overtravel = 0.0
        force = 0.0
        for drive in self.drives.values():
            rod = drive.rod
            length_mm = plant.rod_length_m(rod) * 1e3
            over = max(self.hard_min_mm - length_mm, length_mm - self.hard_max_mm)
            if over > overtravel:
                overtravel = over
            f = abs(plant.rod_force_N(rod))
            if f > force:
                force = f
            if safe:
                stage = drive.stage
                moving = abs(plant.motor_speed_rad_s(rod) * self._m_per_rad) >= REST_SPEED_M_S
                driving = stage.mode == power_stage.TORQUE or (
                    stage.mode == power_stage.BRAKE and stage.brake_speed_ref != 0.0
                )
                safe = not (moving or driving)
        for outcome in self.outcomes:
            if outcome.t_inject_us is not None:
                outcome.sample(now_us, safe, overtravel, force)

    def results(self) -> list[dict]:
        """The `injected` list of the run's JSON, one object per spec in order."""
        truths = [self.plant.truth(rod) for rod in range(ids.N_RODS)]
        for outcome in self.outcomes:
            outcome.finish(truths, self.hard_min_mm, self.hard_max_mm)
        return [o.as_dict() for o in self.outcomes]


def _frozen(value, sensor):
    """A sensor stuck at its last output (the healthy reading if there is none yet)."""
    return value if sensor.last is None else sensor.last


def _offset(amount: int):
    def fault(value, _sensor):
        return value + amount

    return fault
