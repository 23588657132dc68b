"""Times the firmware's control cycle by replaying recorded inputs; CPython and MicroPython.

    python3|micropython hostsim/bench/firmware_replay.py REPO_ROOT EVENTS.txt

EVENTS.txt (written by hostsim/bench/firmware_step.py): a JSON header line {"tracker":
{"module", "class", "kwargs"}, "ramp_us", "cycle_us", "skip_cycles"}, then one event per
line, "r T CAN_ID HEXDATA" (a frame delivered at T us) or "s T" (a step at T us), read one
at a time so that MicroPython's heap holds only the controller.

A cycle is everything the controller did since its previous completed control cycle
(receptions and steps); cycles before skip_cycles and outside RUN are left out. Per module
(the methods the cycle calls, wrapped in clocks): measure (RodMeasurements.update), the
supervisor's check and limit, the reference, the tracker, CANopen reception; the rest of
step and receive is the controller's own. Prints one JSON object: per-cycle lists in
nanoseconds (microsecond resolution on MicroPython) and the interpreter.
"""

import json
import sys

sys.path.insert(0, sys.argv[1])

from firmware import rehab_motion  # noqa: E402
from firmware.controller import PHASE_RUN, ControllerConfig, ControllerNode  # noqa: E402
from firmware.posture_reference import PostureMotion  # noqa: E402
from protocol.frame import Frame  # noqa: E402

try:
    from time import perf_counter_ns as clock

    def elapsed_ns(t1, t0):
        return t1 - t0

    INTERPRETER = "cpython"
except ImportError:  # MicroPython: microsecond ticks that wrap
    from time import ticks_diff
    from time import ticks_us as clock

    def elapsed_ns(t1, t0):
        return ticks_diff(t1, t0) * 1000

    INTERPRETER = "micropython"


def make(spec):
    """The configuration a {module, class, kwargs} description names (nested ones too)."""
    module = __import__(spec["module"], None, None, [spec["class"]])
    if "args" in spec:
        return getattr(module, spec["class"])(*spec["args"])
    kwargs = {}
    for name, value in spec["kwargs"].items():
        if isinstance(value, dict) and "class" in value:
            value = make(value)
        kwargs[name] = value
    return getattr(module, spec["class"])(**kwargs)


def build(header):
    tracker = make(header["tracker"])
    reference = PostureMotion(rehab_motion.lumbar(ramp_us=header["ramp_us"]))
    return ControllerNode(ControllerConfig(tracker, reference, cycle_us=header["cycle_us"]))


MODULES = ("measure", "supervisor_check", "reference", "tracker", "supervisor_limit", "canopen")
acc = {}


def wrap(obj, name, key):
    fn = getattr(obj, name)
    acc[key] = 0

    def timed(*args):
        t0 = clock()
        out = fn(*args)
        acc[key] += elapsed_ns(clock(), t0)
        return out

    setattr(obj, name, timed)


def main():
    with open(sys.argv[2]) as f:
        header = json.loads(f.readline())
        node = build(header)
        wrap(node.meas, "update", "measure")
        wrap(node.supervisor, "check", "supervisor_check")
        wrap(node.supervisor, "limit", "supervisor_limit")
        wrap(node.reference, "evaluate", "reference")
        wrap(node.tracker, "update", "tracker")
        wrap(node.master, "on_frame", "canopen")
        skip = header["skip_cycles"]
        total = []
        steps = []
        receives = []
        per_module = {}
        for key in MODULES:
            per_module[key] = []
        window_step = 0
        window_receive = 0
        for line in f:
            parts = line.split()
            if parts[0] == "r":
                frame = Frame(int(parts[2]), bytes.fromhex(parts[3]) if len(parts) > 3 else b"")
                t_us = int(parts[1])
                t0 = clock()
                node.receive(frame, t_us)
                window_receive += elapsed_ns(clock(), t0)
                continue
            cycles = node.cycles_run
            t_us = int(parts[1])
            t0 = clock()
            node.step(t_us)
            window_step += elapsed_ns(clock(), t0)
            if node.cycles_run == cycles:
                continue
            if node.cycles_run > skip and node.phase == PHASE_RUN:
                total.append(window_step + window_receive)
                steps.append(window_step)
                receives.append(window_receive)
                for key in MODULES:
                    per_module[key].append(acc[key])
            window_step = 0
            window_receive = 0
            for key in MODULES:
                acc[key] = 0
    print(
        json.dumps(
            {
                "interpreter": INTERPRETER,
                "cycles": len(total),
                "total_ns": total,
                "step_ns": steps,
                "receive_ns": receives,
                "modules_ns": per_module,
            }
        )
    )


main()
