"""Replays recorded inputs into firmware.controller.ControllerNode; runs on MicroPython too.

    micropython tests/mpy_controller_replay.py REPO_ROOT EVENTS.json

EVENTS.json: {"pd": [7 ints] or "backstepping": [BacksteppingConfig.args()],
"reference": ["rod_moves", [[repeat, [[duration_us, target_um], ...]] x4]] or
["lumbar", ramp_us], "cycle_us": int,
"events": [["r", t, can_id, [bytes]] | ["s", t], ...], optional "sync": [the name of a
firmware.synchronisation config class, [its ints]] (the tracker then synchronised)}. Prints one JSON
list: for each "s" event, the frames the step returned as [can_id, [bytes]] lists, then
the controller's telemetry at the end.
"""

import json
import sys

sys.path.insert(0, sys.argv[1])

from firmware import rehab_motion, synchronisation  # noqa: E402
from firmware.backstepping import BacksteppingConfig  # noqa: E402
from firmware.controller import ControllerConfig, ControllerNode  # noqa: E402
from firmware.posture_reference import PostureMotion  # noqa: E402
from firmware.rod_control import RodPdConfig  # noqa: E402
from firmware.trajectory import MoveSequence, RodMoves  # noqa: E402
from protocol.frame import Frame  # noqa: E402

with open(sys.argv[2]) as f:
    spec = json.load(f)

if "backstepping" in spec:
    tracker = BacksteppingConfig(*spec["backstepping"])
else:
    tracker = RodPdConfig(*spec["pd"])
if spec.get("sync"):
    name, args = spec["sync"]
    tracker = synchronisation.SynchronisedTrackerConfig(
        tracker, getattr(synchronisation, name)(*args)
    )
kind, data = spec["reference"]
if kind == "rod_moves":
    reference = RodMoves([MoveSequence([tuple(m) for m in moves], rep) for rep, moves in data])
else:
    reference = PostureMotion(rehab_motion.lumbar(ramp_us=data))
node = ControllerNode(ControllerConfig(tracker, reference, cycle_us=spec["cycle_us"]))
outputs = []
for event in spec["events"]:
    if event[0] == "r":
        node.receive(Frame(event[2], bytes(event[3])), event[1])
    else:
        frames = node.step(event[1])
        outputs.append([[f.can_id, list(f.data)] for f in frames])
outputs.append([node.cycles_run, node.phase, node.ref_um, node.torque_permille, node.stale_rods])
print(json.dumps(outputs))
