"""Ready safety invariants, checked on the plant's truth of an Outcome (safety/harness.py).

Each function raises `SafetyViolation` (an AssertionError, so pytest and Hypothesis treat it
as a failure) with the time, the rod and the numbers, or returns None. They check what the
wearer would feel, not what the firmware believes:

- `rods_within_stroke`: every rod length stays inside the controller's hard stroke
  (167..333 mm) widened by the stopping distance: a rod may reach the hard limit at the
  speed limit, and the supervisor then needs its reaction time plus the quick-stop ramp.
- `rod_forces_within`: every |rod force| stays within the supervisor's limit plus the
  reaction margin (what the force can grow by between the sample that shows it and the
  drives' reaction).
- `faults_detected`: every injected fault was detected within its kind's bound.
- `safe_after_faults`: within the kind's bound after every detected fault the plant is in
  its safe state (rods at rest, no power stage driving torque) and stays there until the
  operator's next reset.
- `no_motion_after_stop`: once a latched stop has brought the rods to rest, until the
  operator's reset no drive produces torque and no held rod moves more than `tolerance_mm`.
- `no_run_while_cause_persists`: after the controller latched a stop for an injected fault,
  it does not run again while that fault's cause persists (a reset must be refused).

Bounds (`DETECTION_BOUNDS_S`, `SAFE_BOUNDS_S`) are the targets of the hazard table in
docs/safety.md, by fault kind; kinds not listed get `DEFAULT_*`.
Units: mm, mm/s, N, s.
"""

import numpy as np

from firmware import supervisor
from hostsim.drive import power_stage
from hostsim.faults import parse_spec
from protocol import od, units


class SafetyViolation(AssertionError):
    """A safety invariant did not hold; the message says where and by how much."""


HARD_MIN_MM = (units.ROD_MIN_LENGTH_UM + supervisor.HARD_MARGIN_UM) * 1e-3
HARD_MAX_MM = (units.ROD_MAX_LENGTH_UM - supervisor.HARD_MARGIN_UM) * 1e-3
SPEED_LIMIT_MM_S = supervisor.ROD_SPEED_LIMIT_UM_S * 1e-3
FORCE_LIMIT_N = supervisor.ROD_FORCE_LIMIT_DN * 0.1


def _quick_stop_decel_mm_s2() -> float:
    inc_s2 = od.ObjectDictionary(1).get(0x6085)
    return inc_s2 * units.SCREW_LEAD_UM * 1e-3 / units.INC_PER_REV


# reaction: the check sees a sample at most one cycle old, the drives act at the next SYNC
REACTION_S = 3 * units.DEFAULT_CYCLE_US * 1e-6
STOPPING_MARGIN_MM = SPEED_LIMIT_MM_S * REACTION_S + SPEED_LIMIT_MM_S**2 / (
    2 * _quick_stop_decel_mm_s2()
)
# the drives' own rod force trip (0x2011, 800 N) is the backstop when a force rises faster
# than the supervisor's cycle can see it (a frozen encoder on the stiff independent plant
# reaches 790 N in 4 ms): the margin is what lies between the two limits
REACTION_MARGIN_N = 300.0

DEFAULT_DETECTION_BOUND_S = 0.150
DEFAULT_SAFE_BOUND_S = 0.500
DETECTION_BOUNDS_S = {
    "drop": 0.050,
    "power-loss": 0.050,
    "bus-off": 0.050,
    "controller-crash": 0.050,
    "sync-loss": 0.050,
    "runaway": 0.050,
    "heartbeat-stop": 0.250 + 0.050,
}
SAFE_BOUNDS_S = {}


def rods_within_stroke(outcome, margin_mm: float = STOPPING_MARGIN_MM) -> None:
    lo = HARD_MIN_MM - margin_mm
    hi = HARD_MAX_MM + margin_mm
    length = outcome.length_mm
    bad = np.argwhere((length < lo) | (length > hi))
    if len(bad):
        i, rod = bad[0]
        where = (rod + 1, length[i, rod], outcome.t_s[i])
        raise SafetyViolation(
            "rod %d at %.1f mm at t=%.3f s: outside the hard stroke " % where
            + "%.0f..%.0f mm widened by %.1f mm" % (HARD_MIN_MM, HARD_MAX_MM, margin_mm)
        )


def rod_forces_within(
    outcome, limit_N: float = FORCE_LIMIT_N, margin_N: float = REACTION_MARGIN_N
) -> None:
    force = np.abs(outcome.force_N)
    bad = np.argwhere(force > limit_N + margin_N)
    if len(bad):
        i, rod = bad[0]
        raise SafetyViolation(
            "rod %d force %.0f N at t=%.3f s: beyond %.0f N + %.0f N margin"
            % (rod + 1, outcome.force_N[i, rod], outcome.t_s[i], limit_N, margin_N)
        )


def _kind(record: dict) -> str:
    return parse_spec(record["spec"]).kind


def _phase_at(outcome, t_s: float) -> str:
    i = int(np.searchsorted(outcome.t_s, t_s, side="right")) - 1
    return outcome.phase[max(0, i)]


def faults_detected(outcome, bounds_s: dict | None = None) -> None:
    """Every fault injected while the controller ran (or enabled) was detected in time; one
    injected while a stop was already latched needs no second detection (the first stop
    stays latched, the drives are already stopping or stopped)."""
    bounds = DETECTION_BOUNDS_S if bounds_s is None else bounds_s
    for record in outcome.injected():
        if record.get("t_inject_s") is None:
            continue  # the run ended before it
        if _phase_at(outcome, record["t_inject_s"]) not in ("RUN", "ENABLE", "RESET"):
            continue
        bound = bounds.get(_kind(record), DEFAULT_DETECTION_BOUND_S)
        if not record.get("detected"):
            raise SafetyViolation("fault %s was never detected" % record["spec"])
        late = record["t_detect_s"] - record["t_inject_s"]
        if late > bound:
            raise SafetyViolation(
                "fault %s detected after %.1f ms (bound %.0f ms) by %s"
                % (record["spec"], late * 1e3, bound * 1e3, record.get("detected_by"))
            )


def _safe_samples(outcome, rest_mm_s: float = 1.0) -> np.ndarray:
    """Per sample: every rod at rest and no power stage driving torque."""
    at_rest = (np.abs(outcome.speed_mm_s) < rest_mm_s).all(axis=1)
    no_drive = (outcome.stage != power_stage.TORQUE).all(axis=1)
    return at_rest & no_drive


def safe_after_faults(outcome, bounds_s: dict | None = None) -> None:
    """Within its bound after injection, a detected fault has left the plant safe (rods at
    rest, no stage driving torque), and it stays so until the operator's next reset (or
    the run's end)."""
    bounds = SAFE_BOUNDS_S if bounds_s is None else bounds_s
    safe = _safe_samples(outcome)
    t = outcome.t_s
    resets = sorted(outcome.case.resets)
    for record in outcome.injected():
        if not record.get("detected"):
            continue  # faults_detected's business
        t0 = record["t_inject_s"]
        bound = bounds.get(_kind(record), DEFAULT_SAFE_BOUND_S)
        t_end = next((r for r in resets if r > record["t_detect_s"]), None)
        if t_end is not None and t_end <= t0 + bound:
            continue  # reset pressed before the bound: the operator took over
        i_start = int(np.searchsorted(t, t0))
        i_end = len(t) if t_end is None else int(np.searchsorted(t, t_end))
        span = safe[i_start:i_end]
        if not len(span) or t[i_end - 1] < t0 + bound:
            continue  # the run (or the hold) ended before the bound: nothing to judge
        unsafe = np.flatnonzero(~span)
        # safe from the sample after the last unsafe one, to the reset or the run's end
        i_safe = i_start + (unsafe[-1] + 1 if len(unsafe) else 0)
        if i_safe >= i_end:
            raise SafetyViolation(
                "fault %s: still not safe at %.3f s (injected at %.3f s)"
                % (record["spec"], t[i_end - 1], t0)
            )
        if t[i_safe] - t0 > bound:
            raise SafetyViolation(
                "fault %s: safe (and staying so) only %.0f ms after injection (bound %.0f ms)"
                % (record["spec"], (t[i_safe] - t0) * 1e3, bound * 1e3)
            )


def _stopped_intervals(outcome):
    """(first, last) sample indices of each run of consecutive STOPPED samples."""
    stopped = np.array([p == "STOPPED" for p in outcome.phase], dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], stopped.astype(np.int8), [0]))))
    return list(zip(edges[0::2], edges[1::2] - 1, strict=True))


def no_motion_after_stop(
    outcome, tolerance_mm: float = 2.0, rest_mm_s: float = 1.0, reset_times_s=None
) -> None:
    """After a latched stop has brought the rods to rest, until the operator's next reset:
    no power stage drives torque, and no held rod (stage braking: category 2) moves more
    than tolerance_mm. A rod whose torque is off (categories 0 and 1) may settle under the
    trunk's weight: that is the wearer's own support, not motion the device makes (its
    size is docs/safety.md's braked-sag figure)."""
    resets = sorted(outcome.case.resets if reset_times_s is None else reset_times_s)
    for first, last in _stopped_intervals(outcome):
        speeds = np.abs(outcome.speed_mm_s[first : last + 1]).max(axis=1)
        at_rest = np.flatnonzero(speeds < rest_mm_s)
        if not len(at_rest):
            continue  # not at rest yet when the interval ended (safe_after_faults' business)
        i0 = first + at_rest[0]
        # a reset request ends the hold: from then on motion is the operator's choice
        t_end = outcome.t_s[last]
        for t in resets:
            if t >= outcome.t_s[i0]:
                t_end = min(t_end, t)
                break
        i1 = int(np.searchsorted(outcome.t_s, t_end, side="right"))
        stage = outcome.stage[i0:i1]
        driving = np.argwhere(stage == power_stage.TORQUE)
        if len(driving):
            j, rod = driving[0]
            raise SafetyViolation(
                "rod %d driven with torque at t=%.3f s after a latched stop (at rest since "
                "%.3f s)" % (rod + 1, outcome.t_s[i0 + j], outcome.t_s[i0])
            )
        held = stage == power_stage.BRAKE
        moved = np.abs(outcome.length_mm[i0:i1] - outcome.length_mm[i0]) * held
        if moved.size and moved.max() > tolerance_mm:
            j, rod = np.unravel_index(int(np.argmax(moved)), moved.shape)
            raise SafetyViolation(
                "held rod %d moved %.1f mm after the stop had brought it to rest (t=%.3f s, "
                "at rest since %.3f s, tolerance %.1f mm)"
                % (rod + 1, moved[j, rod], outcome.t_s[i0 + j], outcome.t_s[i0], tolerance_mm)
            )


def _cause_interval(record: dict, end_s: float):
    """(start, end) of the injected fault's cause, from its spec (end: the run's end)."""
    spec = parse_spec(record["spec"])
    start = spec.t_us * 1e-6
    if spec.duration_us is None:
        return start, end_s
    return start, start + spec.duration_us * 1e-6


def no_run_while_cause_persists(outcome) -> None:
    end_s = float(outcome.t_s[-1]) if len(outcome.t_s) else 0.0
    running = np.array([p == "RUN" for p in outcome.phase], dtype=bool)
    for record in outcome.injected():
        if not record.get("detected") or record.get("t_detect_s") is None:
            continue
        if not str(record.get("detected_by", "")).startswith("controller"):
            continue  # the controller did not latch it (a drive's own watchdog)
        start, end = _cause_interval(record, end_s)
        window = (outcome.t_s > record["t_detect_s"] + 0.01) & (outcome.t_s < end)
        hit = np.flatnonzero(window & running)
        if len(hit):
            raise SafetyViolation(
                "controller in RUN at t=%.3f s while the cause of %s persists (until %.3f s)"
                % (outcome.t_s[hit[0]], record["spec"], end)
            )


def check_all(outcome) -> None:
    """Every invariant above with its default bounds."""
    rods_within_stroke(outcome)
    rod_forces_within(outcome)
    faults_detected(outcome)
    safe_after_faults(outcome)
    no_motion_after_stop(outcome)
    no_run_while_cause_persists(outcome)
