"""Speed and memory of `exohil check` on a long trace (10^6 frames by default).

    python bench/bench_check.py [--frames N] [--format log|asc|blf|trc|csv] [--trace FILE]

Writes (once; an existing --trace file is reused) a lumbar run long enough for N frames
(about 4730 frames per simulated second: SYNC, 4 TPDO1, 4 RPDO1, TPDO2 every 10th cycle,
heartbeats), then checks it in a child process per size, N/10 and N frames, and prints
wall and CPU seconds, frames per CPU second and the child's peak resident memory: equal
peaks for both sizes are the constant-memory claim (python-can's import alone holds most
of it). Speed is measured here, never asserted in tests.
"""

import argparse
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

FRAMES_PER_S = 4730

_CHILD = """
import resource, sys, time
from hostsim.check.engine import check_trace
t = time.perf_counter()
cpu = time.process_time()
r = check_trace(sys.argv[1])
wall = time.perf_counter() - t
cpu = time.process_time() - cpu
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(r.frames, wall, cpu, peak, r.findings.total)
"""


def write_trace(path: str, frames: int) -> None:
    from hostsim.canio import FrameLogger
    from hostsim.runner import LockstepRunner, RunConfig
    from hostsim.scenario import SCENARIOS

    duration = frames / FRAMES_PER_S + 1
    runner = LockstepRunner(SCENARIOS["lumbar"](), RunConfig(duration_s=duration, seed=0))
    logger = FrameLogger(path)
    runner.add_listener(logger)
    t = time.perf_counter()
    runner.run()
    logger.close()
    print(
        f"wrote {path}: {logger.frames} frames, {duration:.0f} s simulated, "
        f"{time.perf_counter() - t:.0f} s wall"
    )


def head(path: str, out: str, frames: int) -> None:
    """The first `frames` lines of a line-per-frame text trace (candump .log)."""
    with open(path, encoding="ascii") as src, open(out, "w", encoding="ascii") as dst:
        for i, line in enumerate(src):
            if i >= frames:
                break
            dst.write(line)


def measure(path: str) -> tuple:
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, path],
        capture_output=True,
        text=True,
        cwd=root,
        check=True,
    ).stdout.split()
    return int(out[0]), float(out[1]), float(out[2]), int(out[3]), int(out[4])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--trace", default="/tmp/exohil-bench-check.log")
    args = parser.parse_args()
    if not os.path.exists(args.trace):
        write_trace(args.trace, args.frames)
    small = args.trace + ".head.log"
    head(args.trace, small, args.frames // 10)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for path in (small, args.trace):
        frames, wall, cpu, peak_kb, violations = measure(path)
        print(
            f"{frames:>9} frames: {wall:6.2f} s wall, {cpu:6.2f} s CPU, "
            f"{frames / cpu:8.0f} frames per CPU second, peak RSS {peak_kb / 1024:.0f} MB, "
            f"{violations} violations"
        )
    os.remove(small)


if __name__ == "__main__":
    main()
