"""How cost grows with simulated time, and what logging adds.

Default lockstep runs of Sizes.growth_s simulated seconds (each a fresh process): CPU time
per simulated second should stay flat (cost linear in simulated time) and so should the
peak resident memory beyond the recorder's per-cycle arrays (maxrss, kB). The longest run
again with `--log` to an .asc file gives the logging overhead (`log_cpu_ratio`).
"""

import tempfile
from pathlib import Path

from hostsim.bench import benchmark
from hostsim.bench.proc import lockstep


@benchmark("growth", "cost and memory against simulated time (10, 40, 160 s), and with --log")
def bench_growth(ctx) -> dict:
    rows = []
    for duration in ctx.sizes.growth_s:
        run = lockstep(duration)
        rows.append(
            {
                "sim_s": run["sim_s"],
                "cpu_s": round(run["cpu_s"], 3),
                "cpu_us_per_cycle": round(run["cpu_s"] * 1e6 / max(1, run["cycles"]), 1),
                "maxrss_kB": run["maxrss_kB"],
            }
        )
    longest = ctx.sizes.growth_s[-1]
    with tempfile.TemporaryDirectory() as tmp:
        log = str(Path(tmp) / "run.asc")
        logged = lockstep(longest, log=log)
        log_bytes = Path(log).stat().st_size
    per_cycle = [r["cpu_us_per_cycle"] for r in rows]
    growth = {
        "runs": rows,
        "cpu_per_cycle_long_over_short": round(per_cycle[-1] / per_cycle[0], 3),
        "maxrss_kB_long_minus_short": rows[-1]["maxrss_kB"] - rows[0]["maxrss_kB"],
        "log_cpu_ratio": round(logged["cpu_s"] / rows[-1]["cpu_s"], 3),
        "log_bytes": log_bytes,
    }
    return {**growth, "headline": {"cost_growth": growth}}
