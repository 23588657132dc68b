"""The safety harness: one lockstep run of a described case, with the plant's truth sampled.

A `SafetyCase` describes a run completely and serialisably (a built-in scenario by name or a
`MotionSpec` of posture amplitudes, seed, plant and its parameters, fault specs, operator
resets), so a case that breaks a property can be written to disk and replayed by anyone.
`run_case(case)` runs it in lockstep and returns an `Outcome`: the run's summary (the
`exohil run --json` object, with its `injected` list) and the plant's truth every
`sample_us` (rod lengths, rod speeds, rod forces, what each drive's power stage does, the
controller's phase and latched stop). The truth is read from the plant, not from what the
firmware believes, so a property checked on it holds for the emulated wearer.

Sampling is on the harness's own clock, not on SYNC, so a run whose controller stops
sending (a crash, a lost SYNC) is still observed. `Outcome.save(directory)` writes the CAN
trace (candump .log), the sampled truth (truth.csv) and the case (case.json);
`replay(path)` runs a saved case again, frame for frame the same.

Units: time s in the arrays (us in specs), lengths mm, speeds mm/s, forces N.
"""

import copy
import csv
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from firmware import rehab_motion
from firmware.controller import PHASE_NAMES
from firmware.posture_reference import PostureMotion
from firmware.supervisor import Supervisor
from firmware.trajectory import MoveSequence, RodMoves
from hostsim.canio import FrameLogger
from hostsim.drive import power_stage
from hostsim.plant.coupled import CoupledParams
from hostsim.runner import LockstepRunner
from hostsim.scenario import NEUTRAL, OPERATOR_RESET, SCENARIOS, Event, Scenario
from hostsim.system import RunConfig
from protocol import units

DEG_URAD = math.pi / 180 * 1e6
LEAD_MM = units.SCREW_LEAD_UM * 1e-3


@dataclass(frozen=True)
class MotionSpec:
    """A posture exercise of the paper's shape (eqs 70-73, every axis in phase), in degrees.

    rotation and lateral are symmetric amplitudes, flexion and extension the two halves of
    beta; period_s 1..600, ramp_s 1..600 (the smooth start; the firmware refuses a ramp or
    period whose worst-case rate or acceleration is beyond its limits, a ValueError).
    Amplitudes may exceed the range of motion on purpose: the supervisor must stop such a
    motion."""

    rotation_deg: float
    flexion_deg: float
    extension_deg: float
    lateral_deg: float
    period_s: float = 20.0
    ramp_s: float = 5.0

    def scenario(self, duration_s: float) -> Scenario:
        motion = rehab_motion.RehabMotion(
            rotation=_axis(self.rotation_deg, self.rotation_deg, self.period_s),
            flexion=_axis(self.flexion_deg, self.extension_deg, self.period_s),
            lateral=_axis(self.lateral_deg, self.lateral_deg, self.period_s),
            ramp_us=int(round(self.ramp_s * 1e6)),
            name="safety-motion",
        )
        return Scenario(
            name="motion(%g, %g, %g, %g deg, %g s)"
            % (
                self.rotation_deg,
                self.flexion_deg,
                self.extension_deg,
                self.lateral_deg,
                self.period_s,
            ),
            description="generated posture exercise",
            reference=PostureMotion(motion),
            initial_lengths_m=NEUTRAL,
            default_duration_s=duration_s,
        )


def _axis(pos_deg: float, neg_deg: float, period_s: float) -> rehab_motion.AxisMotion:
    return rehab_motion.AxisMotion(
        int(round(pos_deg * DEG_URAD)), int(round(neg_deg * DEG_URAD)), int(round(period_s * 1e6))
    )


@dataclass(frozen=True)
class RodMovesSpec:
    """Minimum-jerk moves of each rod: per rod a tuple of (duration_s, target_length_mm).

    Targets may lie beyond the stroke (165..335 mm) on purpose: the supervisor's soft walls
    and hard stroke must hold the rods in. The rods start at the neutral length."""

    moves: tuple

    def scenario(self, duration_s: float) -> Scenario:
        sequences = []
        for rod_moves in self.moves:
            moves = tuple(
                (int(round(d_s * 1e6)), int(round(length_mm * 1e3))) for d_s, length_mm in rod_moves
            )
            sequences.append(MoveSequence(moves))
        return Scenario(
            name="rod-moves",
            description="generated rod moves",
            reference=RodMoves(sequences),
            initial_lengths_m=NEUTRAL,
            default_duration_s=duration_s,
        )


@dataclass(frozen=True)
class SafetyCase:
    """One run, described completely: what `run_case` runs and `Outcome.save` writes.

    scenario: a built-in scenario's name, a MotionSpec or a RodMovesSpec; faults: fault specs as
    `exohil run --fault` takes them (docs/faults.md); resets: times (s) at which the
    operator presses reset; strap_stiffness_N_per_m and muscle_share: the coupled plant's
    (None: defaults); sample_us: the truth's sampling interval; supervisor: overrides of the
    controller's supervisor limits (firmware.supervisor.SupervisorConfig attribute names
    and integer values, a dict or (name, value) pairs, e.g. {"rom_limits_urad": (2_000_000,)
    * 4} to widen the range of motion so that posture motions reach the stroke checks;
    stored as sorted pairs)."""

    scenario: str | MotionSpec | RodMovesSpec = "nominal"
    duration_s: float = 2.0
    seed: int = 0
    plant: str = "coupled"
    faults: tuple[str, ...] = ()
    resets: tuple[float, ...] = ()
    strap_stiffness_N_per_m: float | None = None
    muscle_share: float | None = None
    sample_us: int = 1000
    supervisor: tuple = ()

    def __post_init__(self):
        items = self.supervisor.items() if isinstance(self.supervisor, dict) else self.supervisor
        pairs = []
        for name, value in items:
            value = tuple(value) if isinstance(value, list | tuple) else value
            pairs.append((str(name), value))
        object.__setattr__(self, "supervisor", tuple(sorted(pairs)))

    def supervisor_config(self, base):
        """The controller's supervisor configuration `base` with this case's overrides (a
        copy; an unknown name or a non-integer value is a ValueError)."""
        config = copy.copy(base)
        for name, value in self.supervisor:
            if not hasattr(base, name) or name == "geometry":
                raise ValueError("supervisor: no limit %r in SupervisorConfig" % name)
            values = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in values):
                raise ValueError("supervisor: %s must be integers, not %r" % (name, value))
            setattr(config, name, value)
        return config

    def build_scenario(self) -> Scenario:
        if isinstance(self.scenario, MotionSpec | RodMovesSpec):
            base = self.scenario.scenario(self.duration_s)
        elif self.scenario in SCENARIOS:
            base = SCENARIOS[self.scenario]()
        else:
            raise ValueError(
                "unknown scenario %r: use a MotionSpec or one of %s"
                % (self.scenario, ", ".join(sorted(SCENARIOS)))
            )
        resets = tuple(Event(float(t), OPERATOR_RESET) for t in self.resets)
        return dataclasses.replace(base, events=base.events + resets)

    def run_config(self) -> RunConfig:
        coupled = None
        if self.strap_stiffness_N_per_m is not None or self.muscle_share is not None:
            if self.plant != "coupled":
                raise ValueError("strap stiffness and muscle share apply to the coupled plant")
            d = CoupledParams()
            strap = d.strap
            trunk = d.trunk
            if self.strap_stiffness_N_per_m is not None:
                strap = dataclasses.replace(strap, stiffness_N_per_m=self.strap_stiffness_N_per_m)
            if self.muscle_share is not None:
                trunk = dataclasses.replace(trunk, muscle_share=self.muscle_share)
            coupled = dataclasses.replace(d, strap=strap, trunk=trunk)
        kwargs = dict(duration_s=self.duration_s, seed=self.seed, plant=self.plant, coupled=coupled)
        if self.faults:
            if "faults" not in {f.name for f in dataclasses.fields(RunConfig)}:
                raise ValueError("this exohil has no fault injection (RunConfig.faults)")
            kwargs["faults"] = tuple(self.faults)
        return RunConfig(**kwargs)

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if isinstance(self.scenario, MotionSpec):
            d["scenario"] = {"motion": dataclasses.asdict(self.scenario)}
        elif isinstance(self.scenario, RodMovesSpec):
            d["scenario"] = {"rod_moves": [[list(m) for m in rod] for rod in self.scenario.moves]}
        d["faults"] = list(self.faults)
        d["resets"] = list(self.resets)
        d["supervisor"] = {name: value for name, value in self.supervisor}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SafetyCase":
        d = dict(d)
        sc = d.get("scenario")
        if isinstance(sc, dict) and "motion" in sc:
            d["scenario"] = MotionSpec(**sc["motion"])
        elif isinstance(sc, dict):
            moves = tuple(tuple((float(a), float(b)) for a, b in rod) for rod in sc["rod_moves"])
            d["scenario"] = RodMovesSpec(moves)
        d["faults"] = tuple(d.get("faults", ()))
        d["resets"] = tuple(d.get("resets", ()))
        d["supervisor"] = d.get("supervisor") or ()
        return cls(**d)

    def command_line(self) -> str | None:
        """The `exohil run` command that replays this case, if the CLI can express it."""
        if not isinstance(self.scenario, str) or self.resets or self.supervisor:
            return None
        words = ["exohil", "run", "--scenario", self.scenario, "--duration", "%g" % self.duration_s]
        words += ["--seed", str(self.seed), "--plant", self.plant]
        if self.strap_stiffness_N_per_m is not None:
            words += ["--strap-stiffness", "%g" % self.strap_stiffness_N_per_m]
        if self.muscle_share is not None:
            words += ["--muscle-share", "%g" % self.muscle_share]
        for spec in self.faults:
            words += ["--fault", spec]
        return " ".join(words)


class _FrameTape:
    """Every delivered frame, for the trace a failing case leaves behind."""

    def __init__(self):
        self.frames = []

    def on_frame(self, frame, now_us, sender):
        self.frames.append((now_us, frame))


@dataclass
class Outcome:
    """What a case did. Arrays have one row per sample (time `t_s`), one column per rod.

    stage: the power stage's mode per drive (hostsim.drive.power_stage OFF, TORQUE, BRAKE);
    phase: the controller's phase name per sample; stop_code: its latched stop (0: none);
    result: the run's summary as `exohil run --json` prints it."""

    case: SafetyCase
    t_s: np.ndarray
    length_mm: np.ndarray
    speed_mm_s: np.ndarray
    force_N: np.ndarray
    stage: np.ndarray
    phase: list
    stop_code: np.ndarray
    result: dict
    frames: list = field(repr=False, default_factory=list)

    def injected(self) -> list:
        return list(self.result.get("injected") or [])

    def save(self, directory: str) -> dict:
        """Write case.json, trace.log (candump) and truth.csv into directory; their paths."""
        os.makedirs(directory, exist_ok=True)
        paths = {
            "case": os.path.join(directory, "case.json"),
            "trace": os.path.join(directory, "trace.log"),
            "truth": os.path.join(directory, "truth.csv"),
        }
        with open(paths["case"], "w") as f:
            json.dump(
                {
                    "case": self.case.as_dict(),
                    "command": self.case.command_line(),
                    "replay": "python -c \"import exohil.testing as t; t.replay('%s')\""
                    % paths["case"],
                    "summary": self.result,
                },
                f,
                indent=2,
                default=str,
            )
        logger = FrameLogger(paths["trace"])
        for now_us, frame in self.frames:
            logger(frame, now_us, -1)
        logger.close()
        with open(paths["truth"], "w", newline="") as f:
            w = csv.writer(f)
            header = ["time_s", "phase", "stop_code"]
            for name in ("length_mm", "speed_mm_s", "force_N", "stage"):
                header += ["rod%d_%s" % (r + 1, name) for r in range(4)]
            w.writerow(header)
            for i in range(len(self.t_s)):
                row = ["%.6f" % self.t_s[i], self.phase[i], int(self.stop_code[i])]
                for arr in (self.length_mm, self.speed_mm_s, self.force_N):
                    row += ["%.4f" % v for v in arr[i]]
                row += [int(v) for v in self.stage[i]]
                w.writerow(row)
        return paths


class Session:
    """A case's lockstep system advanced step by step, with its truth sampled as it goes.

    `advance_to(t_s)` runs to a time (scenario events and operator resets at their times,
    a truth sample every case.sample_us); `request_reset()` presses reset now (and records
    it in the outcome's case, so a saved trace replays it); `outcome()` is what ran so far.
    Stateful tests drive a Session; `run_case` runs one to the case's end."""

    def __init__(self, case: SafetyCase):
        self.case = case
        self.runner = LockstepRunner(case.build_scenario(), case.run_config())
        if case.supervisor:  # before the first step: the run is supervised so from boot on
            controller = self.runner.controller
            config = case.supervisor_config(controller.config.supervisor)
            controller.config.supervisor = config
            controller.supervisor = Supervisor(config)
        self.tape = _FrameTape()
        self.runner.add_probe(self.tape)
        self.resets_pressed: list[float] = []
        self.injected_specs: list[str] = []
        events = sorted(self.runner.scenario.events, key=lambda e: e.time_s)
        self._events = [(int(round(e.time_s * 1e6)), e) for e in events]
        self._rows: list = []
        self._t_us = 0
        self._wall_s = 0.0
        self._mm_per_rad = LEAD_MM / (2 * math.pi)
        self._sample()

    @property
    def now_s(self) -> float:
        return self._t_us * 1e-6

    def _sample(self) -> None:
        plant = self.runner.plant
        drives = self.runner.drives
        k = self._mm_per_rad
        controller = self.runner.controller
        # every millisecond: raw numbers only (the phase's name is looked up in outcome())
        self._rows.append(
            (
                self._t_us * 1e-6,
                [plant.rod_length_m(r) * 1e3 for r in range(4)],
                [plant.motor_speed_rad_s(r) * k for r in range(4)],
                [plant.rod_force_N(r) for r in range(4)],
                [drives[r].stage.mode for r in range(4)],
                controller.phase,
                controller.supervisor.stop_code,
            )
        )

    def advance_to(self, t_s: float) -> None:
        end_us = int(round(t_s * 1e6))
        runner = self.runner
        wall0 = time.perf_counter()
        step = self.case.sample_us
        while self._t_us < end_us:
            t = min(end_us, self._t_us + step)
            while self._events and self._events[0][0] <= t:
                t_event, event = self._events.pop(0)
                runner.run_until(t_event)
                runner.apply_event(event, t_event)
            runner.run_until(t)
            self._t_us = t
            self._sample()
        self._wall_s += time.perf_counter() - wall0

    def request_reset(self) -> None:
        self.runner.controller.request_reset()
        self.resets_pressed.append(self.now_s)

    def inject(self, spec: str) -> str:
        """Inject a fault now: spec without its time (`encoder-freeze:2`, `push:1+200ms:300N`)
        or with one at or after now. Returns the spec as scheduled (with its time), which the
        outcome's case lists, so that a saved case replays it."""
        from hostsim.faults import with_time

        text = with_time(spec, self._t_us).text
        self.runner.inject(text)
        self.injected_specs.append(text)
        return text

    def outcome(self) -> Outcome:
        rows = self._rows
        case = self.case
        if self.resets_pressed or self.injected_specs:
            resets = tuple(sorted(case.resets + tuple(self.resets_pressed)))
            faults = case.faults + tuple(self.injected_specs)
            case = dataclasses.replace(case, resets=resets, faults=faults, duration_s=self.now_s)
        return Outcome(
            case=case,
            t_s=np.array([r[0] for r in rows]),
            length_mm=np.array([r[1] for r in rows]).reshape(-1, 4),
            speed_mm_s=np.array([r[2] for r in rows]).reshape(-1, 4),
            force_N=np.array([r[3] for r in rows]).reshape(-1, 4),
            stage=np.array([r[4] for r in rows], dtype=np.int8).reshape(-1, 4),
            phase=[PHASE_NAMES[r[5]] for r in rows],
            stop_code=np.array([r[6] for r in rows], dtype=np.int32),
            result=self.runner.result(self._wall_s).as_dict(),
            frames=list(self.tape.frames),
        )


def run_case(case: SafetyCase) -> Outcome:
    """Run a case in lockstep to its end, sampling the plant's truth every case.sample_us."""
    session = Session(case)
    session.advance_to(case.duration_s)
    return session.outcome()


STAGE_OFF = power_stage.OFF
STAGE_TORQUE = power_stage.TORQUE
STAGE_BRAKE = power_stage.BRAKE


def replay(path: str) -> Outcome:
    """Run a saved case (case.json, or the folder holding it) again."""
    if os.path.isdir(path):
        path = os.path.join(path, "case.json")
    with open(path) as f:
        return run_case(SafetyCase.from_dict(json.load(f)["case"]))
