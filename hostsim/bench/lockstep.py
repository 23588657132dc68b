"""The default lockstep run: real-time factor, its cost split, and the overhead ratio.

- realtime_factor: simulated seconds / wall seconds of `exohil run`'s default (default
  scenario and plant, every firmware function), run without cost accounting, each repeat a
  fresh process; also by CPU time (`realtime_factor_cpu`, less moved by other load).
- split: one run with `account_costs=True` (clocks around every call: a few per cent slower
  than the plain run) gives microseconds per 2 ms cycle for firmware, drives, plant, bus,
  listeners (logging; none here) and the runner's own share, and
- overhead_ratio: that run's wall time over its firmware steps' own time (1.0 would be a
  free simulator).
With a baseline checkout the same figures are measured there and `speedup` is
baseline CPU time / ours, both from this one run.
"""

from hostsim.bench import benchmark
from hostsim.bench.proc import lockstep
from hostsim.bench.stats import summary


def _measure(sizes, root) -> dict:
    plain = [lockstep(sizes.run_s, root) for _ in range(sizes.repeats)]
    split_runs = [
        lockstep(sizes.run_s, root, account_costs=True) for _ in range(max(1, sizes.repeats - 2))
    ]
    keys = sorted({k for run in split_runs for k in run["cost"]})
    split = {k: summary([r["cost"].get(k, 0.0) for r in split_runs]) for k in keys}
    return {
        "sim_s": plain[0]["sim_s"],
        "cycles": plain[0]["cycles"],
        "realtime_factor": summary([r["sim_s"] / r["wall_s"] for r in plain]),
        "realtime_factor_cpu": summary([r["sim_s"] / r["cpu_s"] for r in plain]),
        "cpu_us_per_cycle": summary([r["cpu_s"] * 1e6 / r["cycles"] for r in plain]),
        "split_us_per_cycle": split,
        "overhead_ratio": summary([r["cost"]["total"] / r["cost"]["firmware"] for r in split_runs]),
        "cpu_s": [r["cpu_s"] for r in plain],
    }


@benchmark(
    "lockstep",
    "real-time factor of the default lockstep run, its cost split per cycle, overhead ratio",
)
def bench_lockstep(ctx) -> dict:
    ours = _measure(ctx.sizes, None)
    out = dict(ours)
    out["headline"] = {
        "realtime_factor": ours["realtime_factor"],
        "overhead_ratio": ours["overhead_ratio"],
    }
    if ctx.baseline is not None:
        base = _measure(ctx.sizes, ctx.baseline)
        out["baseline"] = base
        out["speedup_cpu"] = summary(
            [b / a for a, b in zip(sorted(ours["cpu_s"]), sorted(base["cpu_s"]), strict=True)]
        )
    return out
