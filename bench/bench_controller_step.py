"""Cost of the whole controller step (one control cycle) on CPython and on MicroPython.

    python bench/bench_controller_step.py [--tracker pd|backstepping] [--sync NAME] [--duration S]

Records a lockstep run of the default scenario (lumbar, coupled plant, LuGre friction)
with the chosen tracker (default backstepping) for --duration simulated seconds (default
7: the 5 s start ramp and two seconds of the exercise), then replays the controller's
inputs (every received frame and every step call, as tests/mpy_controller_replay.py does)
into a fresh firmware.controller.ControllerNode, here and under the `micropython` binary
($EXOHIL_MICROPYTHON or PATH), timing each call. Reported per interpreter, over the steps
that ran a control cycle in RUN (measure, supervisor, posture reference, tracker, limit,
pack): min, mean, median, 99th percentile and max of the step in us (wall time: on a
loaded machine the min and the median are the figures to read), the same of the tracker's
update alone, the frame handling per cycle (receive calls, mean), and on MicroPython the
heap in use after the build and the bytes a control step allocates (mean, gc disabled
around the step). The replayed outputs are checked against the recorded ones (a checksum
of every frame: the replay is the same run).
Speed is measured here, never asserted in tests.
"""

import gc
import json
import sys

IS_MPY = sys.implementation.name == "micropython"
ALLOC_EVERY = 7  # sample the allocation of every 7th step (steps alternate SYNC / control)

if IS_MPY:
    import time

    def now_us():
        return time.ticks_us()

    def since_us(t0):
        return time.ticks_diff(time.ticks_us(), t0)

else:
    import time

    def now_us():
        return time.perf_counter_ns() // 1000

    def since_us(t0):
        return time.perf_counter_ns() // 1000 - t0


def build(spec):
    from firmware import rehab_motion
    from firmware.backstepping import BacksteppingConfig
    from firmware.controller import ControllerConfig, ControllerNode
    from firmware.posture_reference import PostureMotion
    from firmware.rod_control import RodPdConfig

    if "backstepping" in spec:
        tracker = BacksteppingConfig(*spec["backstepping"])
    else:
        tracker = RodPdConfig(*spec["pd"])
    if spec.get("sync"):
        from firmware import synchronisation

        name, args = spec["sync"]
        tracker = synchronisation.SynchronisedTrackerConfig(
            tracker, getattr(synchronisation, name)(*args)
        )
    reference = PostureMotion(rehab_motion.lumbar(ramp_us=spec["ramp_us"]))
    return ControllerNode(ControllerConfig(tracker, reference, cycle_us=spec["cycle_us"]))


def _stats(values):
    if not values:
        return [0, 0, 0, 0, 0]
    s = sorted(values)
    return [s[0], sum(s) // len(s), s[len(s) // 2], s[(len(s) * 99) // 100], s[-1]]


def checksum(h, frames):
    """A running 32-bit checksum of the frames a step returned (ids and bytes)."""
    for can_id, data in frames:
        h = (h * 31 + can_id) & 0xFFFFFFFF
        for b in data:
            h = (h * 31 + b) & 0xFFFFFFFF
    return h


def replay(spec, events):
    """Replay the recorded events (an iterable: the child reads them one line at a time,
    so that its heap holds the controller, not the recording); the timings, with a
    checksum of every output frame. The garbage collector runs as it would on the target:
    its pauses are part of the steps' times. Allocation is sampled on every ALLOC_EVERY-th
    step, with the collector held off for that step."""
    from protocol.frame import Frame

    gc.collect()
    node = build(spec)
    gc.collect()
    heap_after_build = gc.mem_alloc() if IS_MPY else -1
    tracker_us = []
    update = node.tracker.update

    def timed_update(meas, refs, torques):
        t0 = now_us()
        update(meas, refs, torques)
        tracker_us.append(since_us(t0))

    node.tracker.update = timed_update
    step_us, recv_us, alloc = [], [], []
    recv_acc = 0
    h = 0
    n_steps = 0
    for event in events:
        if event[0] == "r":
            frame = Frame(event[2], bytes(event[3]))
            t0 = now_us()
            node.receive(frame, event[1])
            recv_acc += since_us(t0)
            continue
        cycles = node.cycles_run
        n_steps += 1
        sample = IS_MPY and n_steps % ALLOC_EVERY == 0
        if sample:
            gc.disable()
            a0 = gc.mem_alloc()
        t0 = now_us()
        frames = node.step(event[1])
        dt = since_us(t0)
        if sample:
            a1 = gc.mem_alloc()
            gc.enable()
        if node.cycles_run != cycles and node.phase == 2:
            step_us.append(dt)
            recv_us.append(recv_acc)
            recv_acc = 0
            if sample:
                alloc.append(a1 - a0)
        h = checksum(h, [(f.can_id, f.data) for f in frames])
    return {
        "interpreter": sys.implementation.name,
        "control_steps": len(step_us),
        "step_us_min_mean_median_p99_max": _stats(step_us),
        "tracker_us_min_mean_median_p99_max": _stats(tracker_us),
        "receive_us_per_cycle_mean": sum(recv_us) // len(recv_us) if recv_us else 0,
        "heap_after_build_bytes": heap_after_build,
        "alloc_bytes_per_step_mean": sum(alloc) // len(alloc) if alloc else -1,
        "output_checksum": h,
    }


def record(tracker, duration_s, sync="parallel"):
    from hostsim.controller_replay import record_controller_run, tracker_spec
    from hostsim.runner import LockstepRunner, RunConfig
    from hostsim.scenario import LUMBAR_RAMP_US, lumbar

    runner = LockstepRunner(
        lumbar(), RunConfig(duration_s=duration_s, seed=0, tracker=tracker, sync=sync)
    )
    events, outputs = record_controller_run(runner)
    spec = tracker_spec(runner.controller.config.tracker, tracker)
    spec["ramp_us"] = LUMBAR_RAMP_US
    spec["cycle_us"] = runner.controller.config.cycle_us
    spec["events"] = events
    return spec, outputs


def main_cpython(argv):
    import argparse
    import os
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root))
    ap = argparse.ArgumentParser(description="cost of the whole controller step")
    ap.add_argument("--tracker", choices=("pd", "backstepping"), default="backstepping")
    ap.add_argument(
        "--sync",
        choices=(
            "parallel",
            "master_slave",
            "relative_coupling",
            "deviation_coupling",
            "mean_deviation_coupling",
        ),
        default="parallel",
    )
    ap.add_argument("--duration", type=float, default=7.0)
    args = ap.parse_args(argv)
    spec, recorded = record(args.tracker, args.duration, args.sync)
    want = 0
    for frames in recorded:
        want = checksum(want, frames)
    results = [replay(spec, spec["events"])]
    exe = os.environ.get("EXOHIL_MICROPYTHON") or shutil.which("micropython")
    if exe:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "events.jsonl"
            with path.open("w") as f:
                f.write(json.dumps({k: v for k, v in spec.items() if k != "events"}) + "\n")
                for event in spec["events"]:
                    f.write(json.dumps(event) + "\n")
            proc = subprocess.run(
                [exe, "-X", "heapsize=64M", __file__, "--child", str(root), str(path)],
                capture_output=True,
                text=True,
                timeout=1200,
            )
        if proc.returncode != 0:
            sys.exit("micropython run failed: " + proc.stderr.strip())
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    for r in results:
        if r["output_checksum"] != want:
            sys.exit("the %s replay differs from the recorded run" % r["interpreter"])
    print(
        "tracker %s, sync %s, %.1f s of lumbar (coupled, lugre), seed 0"
        % (args.tracker, args.sync, args.duration)
    )
    for r in results:
        print(json.dumps(r))


def main_child(root, path):
    sys.path.insert(0, root)

    def lines(f):
        for line in f:
            yield json.loads(line)

    with open(path) as f:
        spec = json.loads(f.readline())
        result = replay(spec, lines(f))
    print(json.dumps(result))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        main_child(sys.argv[2], sys.argv[3])
    else:
        main_cpython(sys.argv[1:])
