"""The firmware's control cycle on CPython and on the MicroPython unix port, per module.

Records what the controller receives and when it steps in a default lockstep run (seed 0),
then replays it into a fresh controller with hostsim/bench/firmware_replay.py under this
CPython and under `micropython -X heapsize=H` (H: Sizes.micropython_heap, 2 MB; the
figure depends on it, a large heap full of data makes each garbage collection slower).
Steady state: cycles in RUN after the first 100. A cycle is everything the four rods need
in one 2 ms period: the receptions (SYNC is the controller's own; four TPDO1, heartbeats)
and the steps (SYNC out, control, four RPDO1).
"""

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from hostsim.bench import ROOT, benchmark, python_exe
from hostsim.bench.stats import percentile, summary

REPLAY = Path(__file__).with_name("firmware_replay.py")
SKIP_CYCLES = 100


def micropython_exe() -> str | None:
    return os.environ.get("EXOHIL_MICROPYTHON") or shutil.which("micropython")


def record(path: Path, duration_s: float, **run_options) -> int:
    """Write the replay file of a default run of duration_s (RunConfig fields in
    run_options change it, e.g. tracker and sync); returns the number of events."""
    from hostsim.runner import LockstepRunner, RunConfig
    from hostsim.scenario import DEFAULT_SCENARIO, LUMBAR_RAMP_US, SCENARIOS

    scenario = SCENARIOS[DEFAULT_SCENARIO]()
    runner = LockstepRunner(scenario, RunConfig(duration_s=duration_s, **run_options))
    from hostsim.controller_replay import describe

    ctrl = runner.controller
    header = {
        "tracker": describe(ctrl.config.tracker),
        "ramp_us": LUMBAR_RAMP_US,
        "cycle_us": ctrl.config.cycle_us,
        "skip_cycles": SKIP_CYCLES,
    }
    lines = [json.dumps(header)]
    receive, step = ctrl.receive, ctrl.step

    def rec_receive(frame, now_us):
        lines.append("r %d %d %s" % (now_us, frame.can_id, bytes(frame.data).hex()))
        return receive(frame, now_us)

    def rec_step(now_us):
        lines.append("s %d" % now_us)
        return step(now_us)

    ctrl.receive, ctrl.step = rec_receive, rec_step
    runner.run()
    path.write_text("\n".join(lines) + "\n")
    return len(lines) - 1


def replay(cmd: list[str], events: Path) -> dict:
    proc = subprocess.run(
        [*cmd, str(REPLAY), str(ROOT), str(events)],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    if proc.returncode != 0:
        raise RuntimeError("firmware replay failed (rc %d): %s" % (proc.returncode, proc.stderr))
    return json.loads(proc.stdout)


def _figures(runs: list[dict]) -> dict:
    """Median over repeats of each repeat's per-cycle median (us), and p90/max of cycles."""

    def per_repeat(key_fn):
        return summary([percentile(key_fn(r), 50) / 1e3 for r in runs])

    out = {
        "cycles": runs[0]["cycles"],
        "total_us": per_repeat(lambda r: r["total_ns"]),
        "total_p90_us": summary([percentile(r["total_ns"], 90) / 1e3 for r in runs]),
        "total_max_us": summary([max(r["total_ns"]) / 1e3 for r in runs]),
        "step_us": per_repeat(lambda r: r["step_ns"]),
        "receive_us": per_repeat(lambda r: r["receive_ns"]),
        "modules_us": {
            key: per_repeat(lambda r, key=key: r["modules_ns"][key])
            for key in runs[0]["modules_ns"]
        },
    }
    return out


@benchmark(
    "firmware_step",
    "the controller's cycle (four rods) per module, CPython and MicroPython, steady state",
)
def bench_firmware_step(ctx) -> dict:
    sizes = ctx.sizes
    with tempfile.TemporaryDirectory() as tmp:
        events = Path(tmp) / "events.txt"
        n_events = record(events, sizes.firmware_s)
        out = {"events": n_events, "recorded_s": sizes.firmware_s, "skip_cycles": SKIP_CYCLES}
        cpy = [replay([python_exe()], events) for _ in range(sizes.repeats)]
        out["cpython"] = _figures(cpy)
        headline = {"firmware_step_us_cpython": out["cpython"]["total_us"]}
        exe = micropython_exe()
        if exe is None:
            out["micropython"] = {"skipped": "micropython binary not found"}
        else:
            heap = sizes.micropython_heap
            mpy = [replay([exe, "-X", "heapsize=" + heap], events) for _ in range(sizes.repeats)]
            out["micropython"] = _figures(mpy)
            out["micropython"]["heap"] = heap
            headline["firmware_step_us_micropython"] = out["micropython"]["total_us"]
    out["headline"] = headline
    return out
