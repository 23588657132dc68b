"""Process start-up: `exohil run --duration 0.1` end to end, CPU time of the process.

`python -m hostsim.cli run --duration 0.1` in a fresh process (what the `exohil` script
does, from this checkout): imports, building the system, 50 cycles, the summary. CPU time
(user + system) of the child, median of Sizes.startup_repeats; wall time beside it. With a
baseline checkout, the same there.
"""

from hostsim.bench import benchmark
from hostsim.bench.proc import run_process
from hostsim.bench.stats import summary

ARGV = ("-m", "hostsim.cli", "run", "--duration", "0.1")


def _measure(repeats: int, root) -> dict:
    runs = [run_process(ARGV, root) for _ in range(repeats)]
    return {
        "cpu_s": summary([r["cpu_s"] for r in runs]),
        "wall_s": summary([r["wall_s"] for r in runs]),
    }


@benchmark("startup", "start-up of `exohil run --duration 0.1`: CPU time of the process")
def bench_startup(ctx) -> dict:
    out = {"command": "python3 " + " ".join(ARGV), **_measure(ctx.sizes.startup_repeats, None)}
    out["headline"] = {"startup_cpu_s": out["cpu_s"]}
    if ctx.baseline is not None:
        out["baseline"] = _measure(ctx.sizes.startup_repeats, ctx.baseline)
    return out
