"""The controller comparison behind `exohil compare`: runs, per-cycle traces and figures.

Each combination (a tracker with a synchronisation strategy, plus the PD baseline: tracker
pd, no synchronisation) runs the same scenario in lockstep, on the same seeds, with LuGre
friction whose mu and v drift, and the same disturbance: the wearer pushing against the
belt at one rod (a `push` fault, hostsim/faults/) for a few seconds. `run_comparison`
returns, per combination, figures aggregated over the seeds and, for the first seed, the
traces the plots draw (hostsim/compare_plot.py).

Figures (over the cycles that tracked; tracking error e_i = reference - plant rod length):
  rms/max_tracking_error_mm    worst rod's RMS of e_i, largest |e_i| of any rod
  rms/max_sync_error_mm        e_1 - e_2: rod 1 vs rod 2 (as the paper's Fig 12). The rods
                               follow different references, so synchronisation is measured
                               on tracking errors, not on lengths (equal errors: in sync)
  rms/max_mean_deviation_mm    e_i - mean_j e_j, over all four rods
  posture_error_deg            largest rotation angle platform vs reference posture (and
                               rms_posture_error_deg); None on the independent plant
  peak_internal_force_N        the coupled plant's largest internal (fighting) force
  peak_torque_mNm              largest motor torque of any rod (the plant's truth)
  electrical_energy_J          energy the four bridges draw, the sum over rods of the time
                               integral of max(0, u i) with u = Ra i + Ke w (no credit for
                               regeneration), sampled at every SYNC
  saturated_cycles             cycles in which the tracker saturated any rod's torque
  stopped_runs                 runs the supervisor stopped (the disturbance is chosen so
                               that none is)
Aggregation over seeds: RMS figures as the RMS of the runs' (equal lengths), maxima and
peaks as the largest, energy and counts as the mean and the sum.
"""

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from hostsim.scenario import SCENARIOS
from hostsim.sync_design import STRATEGIES
from hostsim.system import RunConfig
from protocol import ids

BASELINE = "pd_baseline"
BASE_TRACKER = "pd"
PUSH_ROD = 2
PUSH_FORCE_N = 100.0  # measured to stay clear of every supervisor limit (docs)
PUSH_START_S = 12.0
PUSH_LENGTH_S = 3.0
FIGURES = (
    "rms_tracking_error_mm",
    "max_tracking_error_mm",
    "rms_sync_error_mm",
    "max_sync_error_mm",
    "rms_mean_deviation_mm",
    "max_mean_deviation_mm",
    "posture_error_deg",
    "rms_posture_error_deg",
    "peak_internal_force_N",
    "peak_torque_mNm",
    "electrical_energy_J",
    "saturated_cycles",
    "stopped_runs",
)


def known_trackers() -> tuple[str, ...]:
    """The trackers this build's RunConfig can select (backstepping: RunConfig.tracker)."""
    if "tracker" in {f.name for f in dataclasses.fields(RunConfig)}:
        return ("pd", "backstepping")
    return ("pd",)


def disturbance(duration_s: float, force_N: float = PUSH_FORCE_N) -> str:
    """The push spec: rod 2 for 3 s from 12 s, or from half-way for a fifth of shorter runs."""
    start_s = min(PUSH_START_S, 0.5 * duration_s)
    length_s = min(PUSH_LENGTH_S, 0.2 * duration_s)
    start_ms = round(start_s * 1000)
    length_ms = max(1, round(length_s * 1000))
    return "push:%d@%dms+%dms:%gN" % (PUSH_ROD, start_ms, length_ms, force_N)


@dataclass(frozen=True)
class Combination:
    name: str  # pd_baseline, or the strategy's name
    tracker: str
    sync: str


def combinations(tracker: str) -> list[Combination]:
    out = [Combination(BASELINE, BASE_TRACKER, "parallel")]
    out += [Combination(s, tracker, s) for s in STRATEGIES]
    return out


class _Probe:
    """Per SYNC: rod forces and the bridges' electrical energy; per cycle: saturation."""

    def __init__(self, plant, controller):
        self.plant = plant
        self.controller = controller
        self.forces_N = []
        self.energy_J = 0.0
        self.saturated = {}
        self._last_us = None
        acts = getattr(plant, "actuators", [])
        self._stages = [getattr(a, "stage", None) for a in acts]

    def on_frame(self, frame, now_us, _sender):
        if frame.can_id != ids.SYNC:
            return
        plant = self.plant
        plant.advance_to(now_us)
        self.forces_N.append([plant.rod_force_N(rod) for rod in range(4)])
        if self._last_us is not None:
            dt = (now_us - self._last_us) * 1e-6
            for rod, stage in enumerate(self._stages):
                if stage is None:
                    continue
                i = stage.current_A
                motor = stage.motor
                u = motor.resistance_ohm * i + motor.back_emf_V_s_per_rad * (
                    plant.motor_speed_rad_s(rod)
                )
                self.energy_J += max(0.0, u * i) * dt
        self._last_us = now_us

    def on_control(self, node):
        if node.tracking():
            self.saturated[node.cycle_index()] = any(node.tracker.saturated)


@dataclass
class RunFigures:
    """One run's figures and, if kept, its traces."""

    figures: dict
    rods: list
    tracker_name: str
    phase: str
    stop_reason: str | None
    traces: dict | None = None


def _rms(x) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def _max_abs(x) -> float | None:
    return float(np.max(np.abs(x))) if len(x) else None


def run_one(
    scenario_name: str,
    plant: str,
    seed: int,
    duration_s: float,
    combo: Combination,
    push: str | None,
    keep_traces: bool = False,
    progress=None,
) -> RunFigures:
    from hostsim.runner import LockstepRunner  # here: `exohil --help` needs no runner

    scenario = SCENARIOS[scenario_name]()
    config = RunConfig(
        duration_s=duration_s,
        seed=seed,
        plant=plant,
        friction="lugre",
        faults=(push,) if push else (),
        sync=combo.sync,
    )
    if combo.tracker != BASE_TRACKER:
        config = dataclasses.replace(config, tracker=combo.tracker)
    runner = LockstepRunner(scenario, config)
    probe = _Probe(runner.plant, runner.controller)
    runner.add_probe(probe)
    result = runner.run(progress)
    rec = runner.recorder
    n = min(rec.n_sync, runner.controller.telemetry()["sync_cycles"], len(probe.forces_N))
    tracking = rec.tracking[:n]
    e = rec.rod_errors_mm(n)
    sync12 = e[:, 0] - e[:, 1] if len(e) else np.zeros(0)
    dev = e - e.mean(axis=1, keepdims=True) if len(e) else np.zeros((0, 4))
    posture = rec.posture_errors_rad(n) if rec.has_posture else np.zeros(0)
    platform = result.platform
    figures = {
        "rms_tracking_error_mm": max(_rms(e[:, rod]) for rod in range(4)) if len(e) else None,
        "max_tracking_error_mm": _max_abs(e),
        "rms_sync_error_mm": _rms(sync12),
        "max_sync_error_mm": _max_abs(sync12),
        "rms_mean_deviation_mm": _rms(dev),
        "max_mean_deviation_mm": _max_abs(dev),
        "posture_error_deg": float(np.degrees(np.max(posture))) if len(posture) else None,
        "rms_posture_error_deg": float(np.degrees(_rms(posture))) if len(posture) else None,
        "peak_internal_force_N": platform["peak_internal_force_N"] if platform else None,
        "peak_torque_mNm": max(r["peak_torque_mNm"] for r in result.rods),
        "electrical_energy_J": probe.energy_J,
        "saturated_cycles": sum(1 for v in probe.saturated.values() if v),
        "stopped_runs": 1 if result.controller_phase != "RUN" else 0,
    }
    if not len(e):
        figures["stopped_runs"] = 1  # never tracked: as good as stopped
    rods = [
        {"rod": rod + 1, "rms_error_mm": _rms(e[:, rod]), "max_error_mm": _max_abs(e[:, rod])}
        for rod in range(4)
    ]
    traces = None
    if keep_traces:
        t = rec.sync_us[:n] * 1e-6
        ref = np.where(tracking[:, None], rec.ref_um[:n] * 1e-3, np.nan)
        true = rec.truth_um[:n] * 1e-3
        traces = {
            "time_s": t,
            "ref_mm": ref,
            "true_mm": true,
            "error_mm": ref - true,
            "force_N": np.array(probe.forces_N[:n]),
        }
    telemetry = runner.controller.telemetry()
    return RunFigures(
        figures,
        rods,
        telemetry["tracker"],
        result.controller_phase,
        telemetry["stop_reason"] or None,
        traces,
    )


def aggregate(runs: list[RunFigures]) -> dict:
    out = {}
    for key in FIGURES:
        values = [r.figures[key] for r in runs if r.figures[key] is not None]
        if not values:
            out[key] = None
        elif key.startswith("rms_"):
            out[key] = float(np.sqrt(np.mean(np.square(values))))
        elif key == "electrical_energy_J":
            out[key] = float(np.mean(values))
        elif key in ("saturated_cycles", "stopped_runs"):
            out[key] = int(sum(values))
        else:
            out[key] = float(max(values))
    return out


@dataclass
class Comparison:
    scenario: str
    plant: str
    tracker: str
    seeds: list
    duration_s: float
    disturbance: str | None
    strategies: dict = field(default_factory=dict)  # name -> aggregated figures
    runs: dict = field(default_factory=dict)  # name -> [RunFigures] per seed
    same_run: dict = field(default_factory=dict)  # name -> the combination it equals

    def traces(self, name: str) -> dict:
        return self.runs[name][0].traces

    def as_dict(self) -> dict:
        strategies = {}
        for name, figures in self.strategies.items():
            runs = self.runs[name]
            entry = dict(figures)
            entry["tracker"] = runs[0].tracker_name
            entry["rods"] = _rods_over_seeds(runs)
            entry["stop_reasons"] = [
                "seed %d: %s" % (seed, _why_stopped(r))
                for seed, r in zip(self.seeds, runs, strict=True)
                if r.figures["stopped_runs"]
            ]
            if name in self.same_run:
                entry["same_run_as"] = self.same_run[name]
            strategies[name] = entry
        ranked = [
            n
            for n in self.strategies
            if n != BASELINE and self.strategies[n]["rms_sync_error_mm"] is not None
        ]
        ranked.sort(key=lambda n: self.strategies[n]["rms_sync_error_mm"])
        return {
            "scenario": self.scenario,
            "plant": self.plant,
            "friction": "lugre (mu, v drifting)",
            "tracker": self.tracker,
            "seeds": list(self.seeds),
            "duration_s": self.duration_s,
            "disturbance": self.disturbance,
            "strategies": strategies,
            "ranking_by_rms_sync_error": ranked,  # the strategies that tracked
        }


def _why_stopped(run: RunFigures) -> str:
    if run.stop_reason:
        return run.stop_reason
    if run.phase == "RUN":
        return "never tracked"
    return "ended in phase %s without tracking" % run.phase


def _rods_over_seeds(runs: list[RunFigures]) -> list[dict]:
    rods = []
    for rod in range(4):
        rms = [r.rods[rod]["rms_error_mm"] for r in runs if r.rods[rod]["rms_error_mm"] is not None]
        mx = [r.rods[rod]["max_error_mm"] for r in runs if r.rods[rod]["max_error_mm"] is not None]
        rods.append(
            {
                "rod": rod + 1,
                "rms_error_mm": float(np.sqrt(np.mean(np.square(rms)))) if rms else None,
                "max_error_mm": float(max(mx)) if mx else None,
            }
        )
    return rods


def run_comparison(
    scenario: str,
    plant: str,
    tracker: str,
    seeds: list[int],
    duration_s: float,
    push: str | None,
    progress=None,
) -> Comparison:
    """Every combination on every seed. progress(sim_s_done_total) after each 0.1 s."""
    if tracker not in known_trackers():
        raise ValueError(
            "unknown tracker %r: this build has %s" % (tracker, ", ".join(known_trackers()))
        )
    out = Comparison(scenario, plant, tracker, list(seeds), duration_s, push)
    done_s = 0.0
    for combo in combinations(tracker):
        if combo.tracker == BASE_TRACKER and combo.sync == "parallel" and combo.name != BASELINE:
            # tracker pd without synchronisation is the baseline itself: the same run
            out.runs[combo.name] = out.runs[BASELINE]
            out.strategies[combo.name] = out.strategies[BASELINE]
            out.same_run[combo.name] = BASELINE
            continue
        runs = []
        for k, seed in enumerate(seeds):

            def tick(t_us, base=done_s):
                if progress is not None:
                    progress(base + t_us * 1e-6)

            runs.append(run_one(scenario, plant, seed, duration_s, combo, push, k == 0, tick))
            done_s += duration_s
        out.runs[combo.name] = runs
        out.strategies[combo.name] = aggregate(runs)
    return out


def total_simulated_s(tracker: str, n_seeds: int, duration_s: float) -> float:
    n = len(combinations(tracker)) - (1 if tracker == BASE_TRACKER else 0)
    return n * n_seeds * duration_s
