"""Hypothesis strategies for safety tests: motions (some beyond the limits), fault schedules,
plant parameters within their bounds, and whole `SafetyCase`s built from them.

Needs Hypothesis (`pip install 'exohil[test]'`). Every strategy draws serialisable
descriptions (hostsim/safety/harness.py), so a failing example is a case that can be saved
and replayed, and Hypothesis shrinks it towards fewer moves, smaller amplitudes, earlier and
shorter faults.

- `rod_moves(beyond_mm, max_moves, move_s)`: minimum-jerk moves per rod, targets up to
  beyond_mm outside the 165..335 mm stroke, move times move_s (default 0.15..1 s: up to
  several times the speed limit; a few seconds: slow enough to reach the stroke limits).
- `motions(max_fraction)`: posture exercises of the paper's shape with amplitudes up to
  max_fraction of the lumbar norms (flexion 60, extension 25, lateral 25, rotation 30 deg);
  beyond 1.0 they leave the range of motion.
- `plant_parameters()`: strap stiffness 10..40 kN/m and muscle share 0.5..0.9 (the coupled
  plant's uncertain parameters, docs/plant.md), as SafetyCase keyword arguments.
- `fault_specs(kinds, start_s, max_duration_s)`: one `exohil run --fault` spec, from the
  kinds `hostsim.faults.KINDS` lists (all by default), with a random target, time, duration
  and value in the kind's range.
- `safety_cases(scenarios, faults, ...)`: SafetyCase with a scenario, 0..max_faults faults,
  optional operator resets, a seed and plant parameters.
Units: mm, s, N, deg.
"""

from hypothesis import strategies as st

from hostsim.safety.harness import MotionSpec, RodMovesSpec, SafetyCase
from protocol import units

STROKE_MIN_MM = units.ROD_MIN_LENGTH_UM * 1e-3
STROKE_MAX_MM = units.ROD_MAX_LENGTH_UM * 1e-3
NORMS_DEG = {"rotation": 30.0, "flexion": 60.0, "extension": 25.0, "lateral": 25.0}


def _times(lo: float, hi: float, step: float = 0.001):
    """Times on a grid (ms by default), so that specs print exactly and shrink to round ones."""
    n_lo = int(round(lo / step))
    n_hi = int(round(hi / step))
    return st.integers(n_lo, n_hi).map(lambda n: round(n * step, 6))


def rod_moves(beyond_mm: float = 20.0, max_moves: int = 3, move_s=(0.15, 1.0)):
    """Per rod 1..max_moves minimum-jerk moves of move_s[0]..move_s[1] s each (on a 50 ms
    grid) to targets up to beyond_mm outside the stroke. Short moves are faster than the
    speed limit; moves of a few seconds stay below it and test the stroke limits alone."""
    lo = STROKE_MIN_MM - beyond_mm
    hi = STROKE_MAX_MM + beyond_mm
    move = st.tuples(_times(move_s[0], move_s[1], 0.05), st.integers(int(lo), int(hi)).map(float))
    rod = st.lists(move, min_size=1, max_size=max_moves).map(tuple)
    return st.tuples(rod, rod, rod, rod).map(RodMovesSpec)


def _valid_motion(spec: MotionSpec) -> bool:
    try:
        spec.scenario(1.0)
    except ValueError:
        return False
    return True


def motions(max_fraction: float = 1.4):
    def amp(norm):
        return st.integers(0, int(round(norm * max_fraction))).map(float)

    return st.builds(
        MotionSpec,
        rotation_deg=amp(NORMS_DEG["rotation"]),
        flexion_deg=amp(NORMS_DEG["flexion"]),
        extension_deg=amp(NORMS_DEG["extension"]),
        lateral_deg=amp(NORMS_DEG["lateral"]),
        period_s=st.sampled_from((20.0, 30.0)),
        ramp_s=st.just(5.0),
    ).filter(_valid_motion)


def plant_parameters():
    return st.fixed_dictionaries(
        {
            "strap_stiffness_N_per_m": st.integers(10, 40).map(lambda k: k * 1e3),
            "muscle_share": st.integers(10, 18).map(lambda k: k * 0.05),
        }
    )


def fault_specs(
    kinds=None,
    start_s=(0.3, 1.5),
    max_duration_s: float = 0.5,
    max_force_N: float = 400.0,
    max_moment_Nm: float = 40.0,
    max_jump_mm: float = 20.0,
    min_jump_mm: float = 1.0,
):
    """One fault spec string of a kind of `kinds` (default: every kind), canonical as
    hostsim.faults.parse_spec writes it. Forces and moments are bounded (default 400 N,
    40 N m: what the drives can hold against; beyond that an external push moves a held rod
    and no controller can prevent it). Encoder jumps are min_jump_mm..max_jump_mm either way
    (a jump below the force-fight tolerance, 6 mm, leaves an offset the supervisor cannot
    tell from the rod's own position once it has stopped: see docs/safety.md)."""
    from hostsim import faults

    names = sorted(faults.KINDS) if kinds is None else list(kinds)
    for name in names:
        if name not in faults.KINDS:
            raise ValueError("unknown fault kind %r: use one of %s" % (name, sorted(faults.KINDS)))
    bounds = {"N": max_force_N, "Nm": max_moment_Nm, "mm": max_jump_mm}
    lows = {"N": 10, "Nm": 1, "mm": max(1, int(round(min_jump_mm)))}
    return st.sampled_from(names).flatmap(
        lambda name: _spec(faults.KINDS[name], start_s, max_duration_s, bounds, lows)
    )


def _spec(kind, start_s, max_duration_s, bounds, lows):
    from hostsim import faults
    from hostsim.faults import kinds as k

    drives = st.sampled_from(("1", "2", "3", "4"))
    targets = {
        k.FRAMES: st.one_of(
            drives,
            st.just("controller"),
            st.sampled_from([hex(base + n) for base in (0x180, 0x200, 0x700) for n in range(1, 5)]),
        ),
        k.NODE: st.one_of(drives, st.just("controller")),
        k.DRIVE: drives,
        k.AXIS: st.sampled_from(("x", "y", "z")),
    }
    target = targets.get(kind.target, st.just(None))
    ms = int(round(max_duration_s * 1e3))
    if kind.duration == k.REQUIRED:
        duration = st.integers(1, min(ms, 50)).map(lambda n: n)
    elif kind.duration == k.OPTIONAL:
        duration = st.one_of(st.none(), st.integers(10, ms))
    else:
        duration = st.none()

    def magnitude(unit, lo):
        hi = int(bounds[unit])
        return st.tuples(st.integers(lo, max(lo, hi)), st.sampled_from((1, -1))).map(
            lambda t: "%d%s" % (t[0] * t[1], unit)
        )

    values = {
        k.PROBABILITY: st.one_of(st.none(), st.integers(1, 10).map(lambda n: "%g" % (n / 10))),
        k.TIME_US: st.integers(1, 20).map(lambda n: "%dms" % n),
        k.FORCE_N: magnitude("N", lows["N"]),
        k.MOMENT_NM: magnitude("Nm", lows["Nm"]),
        k.LENGTH_MM: magnitude("mm", lows["mm"]),
    }
    value = values.get(kind.value, st.none())

    def text(parts):
        target, t_s, duration_ms, value = parts
        spec = kind.name
        if target is not None:
            spec += ":" + target
        spec += "@%gs" % t_s
        if duration_ms is not None:
            spec += "+%dms" % duration_ms
        if value is not None:
            spec += ":" + value
        return faults.parse_spec(spec).text

    return st.tuples(target, _times(*start_s), duration, value).map(text)


@st.composite
def safety_cases(
    draw,
    scenarios=None,
    faults=None,
    max_faults: int = 1,
    duration_s: float = 2.0,
    resets: bool = True,
    plant: str = "coupled",
):
    scenario = draw(rod_moves() if scenarios is None else scenarios)
    specs = ()
    if faults is not None and max_faults > 0:
        specs = tuple(draw(st.lists(faults, min_size=1, max_size=max_faults)))
    reset_times = ()
    if resets:
        reset_times = tuple(draw(st.lists(_times(0.5, duration_s, 0.05), max_size=2, unique=True)))
    params = draw(plant_parameters()) if plant == "coupled" else {}
    return SafetyCase(
        scenario=scenario,
        duration_s=duration_s,
        seed=draw(st.integers(0, 2**16)),
        plant=plant,
        faults=specs,
        resets=tuple(sorted(reset_times)),
        **params,
    )
