"""The benchmark registry behind `exohil bench`: named benchmarks, sizes, one JSON document.

A benchmark is a function `fn(ctx: Context) -> dict` registered with `@benchmark(name,
description)` in one of the modules listed in MODULES (ctx.sizes: how big; ctx.baseline:
another checkout of the repository, or None, for before/after figures in one run, which
the benchmarks that run the code in subprocesses measure there too); its dict holds its
figures (each a `stats.summary` of repeats: median, min, max, n) and may name headline figures under
"headline" (the issue's JSON keys: realtime_factor, overhead_ratio, ...), which `run`
gathers at the top of the document. A benchmark that cannot run here (no valgrind, no
micropython) returns {"skipped": reason}.

To add one: write a module here with decorated functions and add its name to MODULES
(campaign throughput, `campaign_speedup_2_workers`, belongs in a `campaign` module).

Sizes: `SIZES["full"]` (the figures of bench/README.md), `SIZES["quick"]` (`--quick`, about a
minute), `SIZES["tiny"]` (the test suite's smoke run: every code path, no meaningful figure).
Speed is measured here and never asserted by a test.
"""

import dataclasses
import importlib
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# modules registering benchmarks, in the order they run
MODULES = ("lockstep", "firmware_step", "bus_virtual", "callgrind", "growth", "startup")


@dataclass(frozen=True)
class Sizes:
    name: str
    repeats: int  # repeats of each timed figure (median and spread over them)
    run_s: float  # simulated seconds of the default run (None-like 0: the scenario's own)
    firmware_s: float  # recorded run replayed into the firmware step benchmark
    bus_cycles: int  # four-drive cycles of the bus comparison
    callgrind_s: tuple  # two run lengths, the difference cancels start-up; (): not run
    growth_s: tuple[float, ...]  # simulated durations of the cost-growth runs
    startup_repeats: int
    micropython_heap: str = "2M"


SIZES = {
    "full": Sizes("full", 5, 0.0, 6.0, 2000, (0.5, 1.5), (10.0, 40.0, 160.0), 7),
    "quick": Sizes("quick", 3, 3.0, 2.0, 500, (0.2, 0.5), (2.0, 4.0, 8.0), 3),
    "tiny": Sizes("tiny", 1, 0.3, 0.6, 20, (), (0.1, 0.2), 1),  # callgrind: minutes
}


@dataclass(frozen=True)
class Context:
    sizes: Sizes
    baseline: Path | None = None  # a checkout to measure as well (before/after)


@dataclass(frozen=True)
class Benchmark:
    name: str
    description: str
    fn: Callable[[Context], dict]


REGISTRY: dict[str, Benchmark] = {}


def benchmark(name: str, description: str):
    """Register fn(ctx) -> dict under name."""

    def register(fn):
        if name in REGISTRY:
            raise ValueError("benchmark %r registered twice" % name)
        REGISTRY[name] = Benchmark(name, description, fn)
        return fn

    return register


def load() -> dict[str, Benchmark]:
    for module in MODULES:
        importlib.import_module("hostsim.bench." + module)
    return REGISTRY


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None


def meta(sizes: Sizes) -> dict:
    return {
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "commit": _commit(),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "sizes": dataclasses.asdict(sizes),
    }


def run(sizes: Sizes, only=None, progress=None, baseline=None, failed=None) -> dict:
    """Run the registered benchmarks (all, or the names in only); one JSON-able document:
    {"meta", "headline": {key: figure}, "benchmarks": {name: dict}}. A benchmark that
    raises is recorded as {"error": text} and, if failed is a list, appended to it as
    (name, text); without that list the exception propagates."""
    registry = load()
    names = list(registry) if not only else list(only)
    unknown = [n for n in names if n not in registry]
    if unknown:
        raise KeyError("unknown benchmark(s): %s" % ", ".join(unknown))
    ctx = Context(sizes, Path(baseline) if baseline is not None else None)
    doc = {"meta": meta(sizes), "headline": {}, "benchmarks": {}}
    if baseline is not None:
        doc["meta"]["baseline"] = str(baseline)
    for name in names:
        if progress is not None:
            progress(name)
        t0 = time.perf_counter()
        try:
            out = registry[name].fn(ctx)
        except Exception as exc:
            if failed is None:
                raise
            failed.append((name, "%s: %s" % (type(exc).__name__, exc)))
            out = {"error": failed[-1][1]}
        out["bench_wall_s"] = time.perf_counter() - t0
        doc["headline"].update(out.pop("headline", {}))
        doc["benchmarks"][name] = out
    doc["meta"]["load_average_1min_end"] = os.getloadavg()[0]
    return doc


def python_exe() -> str:
    """The interpreter to run benchmark subprocesses with (the real binary, not a shim)."""
    return os.path.realpath(sys.executable)
