"""The fault kinds: name, what it targets, what its value is, and what it does (as data).

Each `Kind` says how its spec is written (hostsim/faults/spec.py parses and checks it) and
one sentence on what the emulation does; hostsim/faults/injector.py does it, `exohil
faults` lists it, docs/faults.md explains it at length.

Targets (`target` of a Kind):
  FRAMES      the frames a node sends (1..4 a drive, `controller`) or one CAN id (0x182)
  NODE        a node: a drive 1..4 or `controller`
  DRIVE       a drive 1..4
  AXIS        a fixed-frame axis of the trunk: x (lateral flexion), y (flexion), z (axial)
  CONTROLLER  the controller, optional in the spec (`overrun@4s:10ms`)
  NONE        no target (the bus or the SYNC)
Values (`value` of a Kind), in the unit the spec writes and FaultSpec.value holds:
  PROBABILITY 0..1 (optional, default 1: every frame), a bare number
  TIME_US     a time with its unit (10ms), held in integer microseconds
  FORCE_N     N, signed (compression positive)
  LENGTH_MM   mm, signed
  MOMENT_NM   Nm, signed (about the target axis)
  NO_VALUE    the kind takes none
Durations: OPTIONAL (none: the fault lasts to the end of the run), REQUIRED, FORBIDDEN.
"""

FRAMES = "frames"
NODE = "node"
DRIVE = "drive"
AXIS = "axis"
CONTROLLER = "controller"
NONE = "none"

PROBABILITY = "probability"
TIME_US = "time"
FORCE_N = "N"
LENGTH_MM = "mm"
MOMENT_NM = "Nm"
NO_VALUE = "none"

OPTIONAL = "optional"
REQUIRED = "required"
FORBIDDEN = "forbidden"

TARGET_TEXT = {
    FRAMES: "a sending node (1..4, controller) or a CAN id (0x182)",
    NODE: "a node: 1..4 or controller",
    DRIVE: "a drive: 1..4",
    AXIS: "a trunk axis: x, y or z (fixed frame)",
    CONTROLLER: "controller (may be left out)",
    NONE: "none",
}
VALUE_TEXT = {
    PROBABILITY: "probability 0..1 per frame (default 1)",
    TIME_US: "a time: 10ms (us, ms, s)",
    FORCE_N: "a force in N, compression positive: 400N",
    LENGTH_MM: "a length in mm: 5mm",
    MOMENT_NM: "a moment in Nm: 40Nm",
    NO_VALUE: "none",
}


class Kind:
    """One fault kind (read-only by convention: the table below is the only instance list)."""

    __slots__ = ("name", "target", "value", "duration", "example", "description")

    def __init__(self, name, target, value, duration, example, description):
        self.name = name
        self.target = target
        self.value = value
        self.duration = duration
        self.example = example
        self.description = description

    @property
    def value_required(self) -> bool:
        return self.value not in (NO_VALUE, PROBABILITY)

    def syntax(self) -> str:
        """The spec's form, e.g. `push:DRIVE@TIME[+DURATION]:FORCE`."""
        text = self.name
        if self.target == CONTROLLER:
            text += "[:controller]"
        elif self.target != NONE:
            text += (
                ":" + {FRAMES: "NODE|ID", NODE: "NODE", DRIVE: "DRIVE", AXIS: "AXIS"}[self.target]
            )
        text += "@TIME"
        if self.duration == OPTIONAL:
            text += "[+DURATION]"
        elif self.duration == REQUIRED:
            text += "+DURATION"
        if self.value == PROBABILITY:
            text += "[:P]"
        elif self.value != NO_VALUE:
            text += ":" + {TIME_US: "TIME", FORCE_N: "FORCE", LENGTH_MM: "LENGTH"}.get(
                self.value, "MOMENT"
            )
        return text

    def as_dict(self) -> dict:
        return {
            "kind": self.name,
            "syntax": self.syntax(),
            "target": TARGET_TEXT[self.target],
            "value": VALUE_TEXT[self.value],
            "duration": self.duration,
            "example": self.example,
            "description": self.description,
        }


_TABLE = (
    Kind(
        "drop",
        FRAMES,
        PROBABILITY,
        OPTIONAL,
        "drop:0x182@3s+300ms",
        "the matching frames never reach the bus (discarded as they enter the sender's "
        "transmit queue)",
    ),
    Kind(
        "delay",
        FRAMES,
        TIME_US,
        OPTIONAL,
        "delay:2@3s+1s:10ms",
        "the matching frames enter the sender's transmit queue VALUE later",
    ),
    Kind(
        "duplicate",
        FRAMES,
        PROBABILITY,
        OPTIONAL,
        "duplicate:controller@3s+100ms",
        "the matching frames are queued twice and go on the bus twice",
    ),
    Kind(
        "corrupt",
        FRAMES,
        PROBABILITY,
        OPTIONAL,
        "corrupt:0x201@3s+50ms:0.2",
        "the matching transmissions fail their CRC: on the bus, delivered to nobody, an "
        "error frame, TEC += 8, retransmitted (bus off after 32 in a row)",
    ),
    Kind(
        "error-frames",
        NONE,
        NO_VALUE,
        REQUIRED,
        "error-frames@3s+5ms",
        "error frames occupy the bus for the duration: the frame on the bus is destroyed, "
        "nothing else gets through, every node's REC counts them",
    ),
    Kind(
        "bus-off",
        NODE,
        NO_VALUE,
        OPTIONAL,
        "bus-off:2@5s",
        "the node goes bus off: its frames stop and it hears nothing; after the duration "
        "it rejoins 128 x 11 recessive bits later",
    ),
    Kind(
        "power-loss",
        DRIVE,
        NO_VALUE,
        OPTIONAL,
        "power-loss:3@4s+200ms",
        "the drive goes dark: silent, deaf, torque off (bridge open), state lost; when "
        "power returns it boots as at power-on",
    ),
    Kind(
        "encoder-freeze",
        DRIVE,
        NO_VALUE,
        OPTIONAL,
        "encoder-freeze:3@4s",
        "the drive's encoder repeats its last reading",
    ),
    Kind(
        "encoder-jump",
        DRIVE,
        LENGTH_MM,
        OPTIONAL,
        "encoder-jump:2@4s:5mm",
        "the drive's encoder reads VALUE (rod length) more from then on",
    ),
    Kind(
        "loadcell-offset",
        DRIVE,
        FORCE_N,
        OPTIONAL,
        "loadcell-offset:1@4s:100N",
        "the drive's load cell reads VALUE more",
    ),
    Kind(
        "loadcell-stuck",
        DRIVE,
        NO_VALUE,
        OPTIONAL,
        "loadcell-stuck:4@4s",
        "the drive's load cell repeats its last reading",
    ),
    Kind(
        "runaway",
        DRIVE,
        NO_VALUE,
        OPTIONAL,
        "runaway:1@3s",
        "the drive's bridge drives the opposite of its current reference (torque and "
        "braking alike): the motor runs away until the bridge is switched off",
    ),
    Kind(
        "push",
        DRIVE,
        FORCE_N,
        OPTIONAL,
        "push:2@3s+500ms:400N",
        "an external force on the rod (compression positive): the actuator and its load "
        "cell feel it",
    ),
    Kind(
        "push-trunk",
        AXIS,
        MOMENT_NM,
        OPTIONAL,
        "push-trunk:y@3s+500ms:40Nm",
        "an external moment on the trunk about a fixed axis (coupled plant only)",
    ),
    Kind(
        "heartbeat-stop",
        NODE,
        NO_VALUE,
        OPTIONAL,
        "heartbeat-stop:4@2s",
        "the node's heartbeat frames (0x700 + node) never reach the bus; the rest of its "
        "traffic goes on",
    ),
    Kind(
        "overrun",
        CONTROLLER,
        TIME_US,
        FORBIDDEN,
        "overrun@4s:10ms",
        "the controller's steps are held back for VALUE (it still receives), then it runs late",
    ),
    Kind(
        "controller-crash",
        CONTROLLER,
        NO_VALUE,
        FORBIDDEN,
        "controller-crash@4s",
        "the controller stops stepping and sending for the rest of the run",
    ),
    Kind(
        "sync-loss",
        NONE,
        NO_VALUE,
        OPTIONAL,
        "sync-loss@3s+20ms",
        "SYNC frames (0x080) never reach the bus; the controller's cycle goes on",
    ),
)

KINDS = {kind.name: kind for kind in _TABLE}
