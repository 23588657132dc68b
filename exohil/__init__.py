"""exohil's Python API: build, run and read lockstep runs of the exoskeleton's control system.

The `exohil` command is a front end to these names; scripts and tests can use them directly:

    import exohil

    result = exohil.run("lumbar", duration_s=5.0, seed=1)       # one lockstep run
    print(result.as_dict()["platform"]["posture_error_deg"])

    scenario = exohil.Scenario(                                   # a scenario of your own
        name="my-fault",
        description="drive 2 loses its encoder at 1 s, the operator resets at 2 s",
        reference=exohil.scenario("nominal").reference,
        initial_lengths_m=exohil.scenario("nominal").initial_lengths_m,
        default_duration_s=3.0,
        events=(
            exohil.Event(1.0, exohil.INJECT_FAULT, rod=1, code=0x7305),
            exohil.Event(1.5, exohil.CLEAR_FAULT, rod=1, code=0x7305),
            exohil.Event(2.0, exohil.OPERATOR_RESET),
        ),
    )
    runner = exohil.LockstepRunner(scenario, exohil.RunConfig(duration_s=3.0))
    runner.add_probe(exohil.CycleRecord("run.csv", runner.plant, runner.drives))
    result = runner.run()

    result = exohil.run("rod-exercise", duration_s=4.0, faults=["push:2@3s+500ms:400N"])
    result.as_dict()["injected"]    # detection, safe time, overtravel, force per fault
    exohil.parse_spec("drop:0x182@3s+300ms").t_us                     # 3000000

Stable names (kept compatible across minor versions; everything else under firmware/,
protocol/ and hostsim/ may move): `run`, `scenario`, `scenarios`, `Scenario`, `Event`,
`INJECT_FAULT`, `CLEAR_FAULT`, `OPERATOR_RESET`, `RunConfig`, `build_system`,
`LockstepRunner` (with `add_probe`, `add_listener`, `run`, `run_until`, `apply_event`,
`result`), `RunResult` (`as_dict()` has the keys of `exohil run --json`), `CycleRecord`,
`read_record`, `FrameLogger`, `__version__`; fault injection (hostsim/faults/, docs/faults.md):
`FaultSpec`, `FaultSpecError`, `parse_spec`, `FAULT_KINDS` (hostsim.faults.KINDS), and
`RunConfig(faults=...)` / `run(..., faults=[...])` taking spec strings or FaultSpec objects.
"""

from importlib import metadata as _metadata

from hostsim.canio import FrameLogger
from hostsim.faults import KINDS as FAULT_KINDS
from hostsim.faults import FaultSpec, FaultSpecError, parse_spec
from hostsim.record import CycleRecord, read_record
from hostsim.runner import LockstepRunner, RunResult
from hostsim.scenario import (
    CLEAR_FAULT,
    INJECT_FAULT,
    OPERATOR_RESET,
    SCENARIOS,
    Event,
    Scenario,
)
from hostsim.system import RunConfig, build_system

try:
    __version__ = _metadata.version("exohil")
except _metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "CLEAR_FAULT",
    "FAULT_KINDS",
    "INJECT_FAULT",
    "OPERATOR_RESET",
    "CycleRecord",
    "Event",
    "FaultSpec",
    "FaultSpecError",
    "FrameLogger",
    "LockstepRunner",
    "RunConfig",
    "RunResult",
    "Scenario",
    "__version__",
    "build_system",
    "parse_spec",
    "read_record",
    "run",
    "scenario",
    "scenarios",
]


def scenarios() -> dict:
    """The built-in scenarios: name -> one-line description."""
    return {name: make().description for name, make in sorted(SCENARIOS.items())}


def scenario(name: str) -> Scenario:
    """A built-in scenario by name (see `scenarios()`)."""
    try:
        return SCENARIOS[name]()
    except KeyError:
        raise ValueError(
            "unknown scenario %r: use one of %s" % (name, ", ".join(sorted(SCENARIOS)))
        ) from None


def run(scenario_or_name="lumbar", duration_s: float | None = None, **config) -> RunResult:
    """Run a scenario (a name or a Scenario) in lockstep and return its result.

    duration_s defaults to the scenario's own; other keywords are RunConfig fields (seed,
    plant, friction, bitrate, faults: a list of spec strings or FaultSpec, ...)."""
    sc = scenario(scenario_or_name) if isinstance(scenario_or_name, str) else scenario_or_name
    if duration_s is None:
        duration_s = sc.default_duration_s
    return LockstepRunner(sc, RunConfig(duration_s=duration_s, **config)).run()
