"""Running benchmark code in a fresh interpreter with a given checkout first on sys.path.

`run_code(code, root)` runs `python -c code` in `root` (this repository, or a baseline
checkout for before/after figures) and returns the JSON object the code printed last, with
the child's CPU time (user + system, s) and wall time added. Code written here must run on
the baseline too: it may only use interfaces both have (and says so where it tries).
"""

import json
import resource
import subprocess
import time
from pathlib import Path

from hostsim.bench import ROOT, python_exe

# one lockstep run in a subprocess: prints {"sim_s", "wall_s", "cpu_s", "cycles", "cost",
# "maxrss_kB" (the process's peak resident memory)}; argv: duration_s, account_costs (0/1),
# log path or ""
LOCKSTEP = r"""
import json, resource, sys, time
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import DEFAULT_SCENARIO, SCENARIOS
duration, account, log = float(sys.argv[1]), sys.argv[2] == "1", sys.argv[3]
scenario = SCENARIOS[DEFAULT_SCENARIO]()
cfg = RunConfig(duration_s=duration or scenario.default_duration_s)
try:
    runner = LockstepRunner(scenario, cfg, account_costs=account)
except TypeError:  # a checkout from before account_costs: it always accounted
    runner = LockstepRunner(scenario, cfg)
logger = None
if log:
    from hostsim.canio import FrameLogger
    logger = FrameLogger(log)
    runner.add_listener(logger)
def peak_kB():
    # VmHWM: this process's own peak (Linux keeps ru_maxrss across exec, so a child
    # started by a big benchmark process would report its parent's peak)
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
c0 = time.process_time()
result = runner.run()
cpu = time.process_time() - c0
if logger is not None:
    logger.close()
print(json.dumps({
    "sim_s": result.sim_time_us / 1e6, "wall_s": result.wall_time_s, "cpu_s": cpu,
    "cycles": result.cycles, "cost": result.cost_us_per_cycle,
    "maxrss_kB": peak_kB(),
}))
"""


def run_process(argv, root: Path | None = None, timeout: float = 3600.0) -> dict:
    """Run python_exe() with argv in root; {"stdout", "rc", "cpu_s", "wall_s"} (the child's
    user + system CPU time: children run one at a time, so the difference is this one)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(
        [python_exe(), *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=str(Path(root or ROOT)),
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError("subprocess failed (rc %d): %s" % (proc.returncode, proc.stderr))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"stdout": proc.stdout, "rc": proc.returncode, "cpu_s": cpu, "wall_s": wall}


def run_code(code: str, root: Path | None = None, args=(), timeout: float = 3600.0) -> dict:
    run = run_process(["-c", code, *args], root, timeout)
    out = json.loads(run["stdout"].strip().splitlines()[-1])
    out["process_cpu_s"] = run["cpu_s"]
    out["process_wall_s"] = run["wall_s"]
    return out


def lockstep(duration_s: float, root=None, account_costs: bool = False, log: str = "") -> dict:
    return run_code(LOCKSTEP, root, (duration_s, int(account_costs), log))
