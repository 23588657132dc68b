"""Fault specs: `KIND[:TARGET]@TIME[+DURATION][:VALUE]` parsed into an immutable FaultSpec.

    drop:0x182@3s+300ms      encoder-freeze:3@4s        push:2@3s+500ms:400N
    corrupt:2@1s+50ms:0.2    overrun@4s:10ms            controller-crash@4s

TIME and DURATION carry a unit: s, ms or us (1.5s, 300ms, 250us), and must come to whole
microseconds; TIME >= 0, DURATION > 0. TARGET and VALUE are what the kind takes
(hostsim/faults/kinds.py): a drive 1..4, `controller`, a CAN id in hex (0x182, 11 bits),
an axis x|y|z; a probability 0..1, a time, a force 400N, a length 5mm, a moment 40Nm.
Numbers are decimals without exponent, signed where the kind allows it.

FaultSpec fields: `kind` (a name of KINDS), `target` (None, an int drive 1..4, the string
"controller", a CAN id as a string "0x182", or an axis "x" | "y" | "z"), `t_us` (int),
`duration_us` (int or None: to the end of the run), `value` (None, a float in the kind's
unit: N, mm, Nm, or a probability; an int of microseconds for time values). `text` is the
canonical spec, which parses back to an equal FaultSpec. A FaultSpec built directly is
checked like a parsed one. Errors are FaultSpecError (a ValueError) with a one-line message
that names the spec and what is wrong.
"""

import math
import re
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation

from hostsim.faults import kinds as k
from hostsim.faults.kinds import KINDS

NODES = (1, 2, 3, 4)
AXES = ("x", "y", "z")
MAX_TIME_US = 7 * 24 * 3600 * 1_000_000  # a week, the longest `exohil run`
MAX_VALUE_TIME_US = 10_000_000  # a delay or an overrun of up to 10 s
VALUE_LIMITS = {k.FORCE_N: 100_000.0, k.LENGTH_MM: 1000.0, k.MOMENT_NM: 10_000.0}
TIME_UNITS = {"s": 1_000_000, "ms": 1000, "us": 1}

_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)"
_QUANTITY = re.compile(r"(" + _NUMBER + r")([A-Za-z]*)\Z")
_CAN_ID = re.compile(r"0[xX][0-9a-fA-F]+\Z")


class FaultSpecError(ValueError):
    pass


def _format_number(value: float) -> str:
    text = format(Decimal(repr(float(value))), "f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def format_time_us(t_us: int) -> str:
    """Canonical time text: seconds from 1 s on (3s, 1.5s, 2.000125s), below that whole
    milliseconds (300ms, 0ms) or else microseconds (250us, 1500us)."""
    if t_us >= 1_000_000:
        whole, frac = divmod(t_us, 1_000_000)
        return ("%d.%06d" % (whole, frac)).rstrip("0").rstrip(".") + "s"
    if t_us % 1000 == 0:
        return "%dms" % (t_us // 1000)
    return "%dus" % t_us


@dataclass(frozen=True)
class FaultSpec:
    kind: str
    target: object = None
    t_us: int = 0
    duration_us: int | None = None
    value: object = None

    def __post_init__(self):
        kind = KINDS.get(self.kind)
        if kind is not None and kind.target == k.CONTROLLER and self.target == "controller":
            object.__setattr__(self, "target", None)  # the only target: written without it
        if kind is not None and kind.value == k.PROBABILITY and self.value == 1:
            object.__setattr__(self, "value", None)  # every frame, the default
        _check(self)
        if kind.value in VALUE_LIMITS:
            object.__setattr__(self, "value", float(self.value))

    @property
    def text(self) -> str:
        kind = KINDS[self.kind]
        out = self.kind
        if self.target is not None and kind.target != k.CONTROLLER:
            out += ":%s" % self.target
        out += "@" + format_time_us(self.t_us)
        if self.duration_us is not None:
            out += "+" + format_time_us(self.duration_us)
        if self.value is not None:
            if kind.value == k.TIME_US:
                out += ":" + format_time_us(self.value)
            elif kind.value == k.PROBABILITY:
                out += ":" + _format_number(self.value)
            else:
                out += ":" + _format_number(self.value) + kind.value
        return out

    def __str__(self) -> str:
        return self.text

    @property
    def can_id(self) -> int | None:
        """The CAN id of a frame fault aimed at one id, else None."""
        if isinstance(self.target, str) and self.target.startswith("0x"):
            return int(self.target, 16)
        return None

    @property
    def node(self):
        """The targeted node (1..4 or "controller"), None for CAN ids, axes and no target."""
        if isinstance(self.target, int) or self.target == "controller":
            return self.target
        return None

    @property
    def end_us(self) -> int | None:
        return None if self.duration_us is None else self.t_us + self.duration_us


def _fail(spec_text: str, reason: str):
    raise FaultSpecError("fault spec %r: %s" % (spec_text, reason))


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check(spec: FaultSpec) -> None:
    """Every field as the kind wants it (a FaultSpec never holds a spec that cannot run)."""
    name = spec.kind if isinstance(spec.kind, str) else repr(spec.kind)
    kind = KINDS.get(spec.kind)
    if kind is None:
        _fail(name, "unknown kind %s: one of %s (`exohil faults`)" % (name, ", ".join(KINDS)))
    where = name
    target = spec.target
    if kind.target == k.FRAMES:
        ok = (
            target in NODES
            or target == "controller"
            or (
                isinstance(target, str)
                and _CAN_ID.match(target) is not None
                and target == "0x%03x" % int(target, 16)
                and int(target, 16) <= 0x7FF
            )
        )
    elif kind.target == k.NODE:
        ok = target in NODES or target == "controller"
    elif kind.target == k.DRIVE:
        ok = target in NODES
    elif kind.target == k.AXIS:
        ok = target in AXES
    elif kind.target == k.CONTROLLER:
        ok = target is None or target == "controller"
    else:
        ok = target is None
    if isinstance(target, bool) or (not ok):
        if target is None:
            _fail(where, "%s needs a target: %s" % (name, k.TARGET_TEXT[kind.target]))
        if kind.target == k.NONE:
            _fail(where, "%s takes no target, got %r" % (name, target))
        _fail(where, "%s target must be %s, got %r" % (name, k.TARGET_TEXT[kind.target], target))
    if not _is_int(spec.t_us) or not 0 <= spec.t_us <= MAX_TIME_US:
        _fail(where, "the time must be 0 us .. a week in whole us, got %r" % (spec.t_us,))
    d = spec.duration_us
    if kind.duration == k.FORBIDDEN and d is not None:
        _fail(where, "%s takes no duration (+...)" % name)
    if kind.duration == k.REQUIRED and d is None:
        _fail(where, "%s needs a duration: +DURATION, e.g. +5ms" % name)
    if d is not None and (not _is_int(d) or not 0 < d <= MAX_TIME_US):
        _fail(where, "the duration must be positive whole us up to a week, got %r" % (d,))
    v = spec.value
    if kind.value == k.NO_VALUE:
        if v is not None:
            _fail(where, "%s takes no value, got %r" % (name, v))
    elif kind.value == k.PROBABILITY:
        if v is not None and (
            isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < v <= 1.0
        ):
            _fail(where, "the probability must be in (0, 1], got %r" % (v,))
    elif v is None:
        _fail(where, "%s needs a value: %s" % (name, k.VALUE_TEXT[kind.value]))
    elif kind.value == k.TIME_US:
        if not _is_int(v) or not 0 < v <= MAX_VALUE_TIME_US:
            _fail(where, "the value must be a time of 1 us .. 10 s in whole us, got %r" % (v,))
    else:
        limit = VALUE_LIMITS[kind.value]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            _fail(where, "the value must be a number of %s, got %r" % (kind.value, v))
        if abs(v) > limit:
            _fail(where, "the value must be within +-%g %s, got %r" % (limit, kind.value, v))


def _time_us(text: str, what: str, spec_text: str) -> int:
    m = _QUANTITY.match(text)
    if m is None or not m.group(2):
        _fail(spec_text, "%s %r needs a unit: s, ms or us (e.g. 300ms)" % (what, text))
    number, unit = m.groups()
    if unit not in TIME_UNITS:
        _fail(spec_text, "%s %r has unit %r: use s, ms or us" % (what, text, unit))
    try:
        us = Decimal(number) * TIME_UNITS[unit]
    except InvalidOperation:
        _fail(spec_text, "%s %r is not a number" % (what, text))
    if us != us.to_integral_value():
        _fail(spec_text, "%s %r is not a whole number of microseconds" % (what, text))
    return int(us)


def _value(kind, text: str, spec_text: str):
    if kind.value == k.NO_VALUE:
        _fail(spec_text, "%s takes no value, got %r" % (kind.name, text))
    if kind.value == k.TIME_US:
        return _time_us(text, "the value", spec_text)
    m = _QUANTITY.match(text)
    if m is None:
        _fail(spec_text, "the value %r is not %s" % (text, k.VALUE_TEXT[kind.value]))
    number, unit = m.groups()
    expected = "" if kind.value == k.PROBABILITY else kind.value
    if unit != expected:
        if expected:
            example = kind.example.rsplit(":", 1)[-1]
            _fail(spec_text, "the value %r needs the unit %s (e.g. %s)" % (text, expected, example))
        _fail(spec_text, "the value %r is a probability: a bare number in (0, 1]" % text)
    return float(number)


def _target(kind, text: str, spec_text: str):
    if text == "controller":
        return text
    if text in AXES and kind.target == k.AXIS:
        return text
    if text.isdigit() and len(text) == 1:
        return int(text)
    if _CAN_ID.match(text) and kind.target == k.FRAMES:
        can_id = int(text, 16)
        if can_id > 0x7FF:
            _fail(spec_text, "CAN id %s is beyond 11 bits (0x7ff)" % text)
        return "0x%03x" % can_id
    if kind.target == k.NONE:
        _fail(spec_text, "%s takes no target, got %r" % (kind.name, text))
    _fail(spec_text, "%s target must be %s, got %r" % (kind.name, k.TARGET_TEXT[kind.target], text))


def parse_spec(text: str) -> FaultSpec:
    """`KIND[:TARGET]@TIME[+DURATION][:VALUE]` -> FaultSpec; FaultSpecError if malformed."""
    if not isinstance(text, str):
        raise FaultSpecError("a fault spec is a string, got %r" % (text,))
    spec_text = text
    text = text.strip()
    if "@" not in text:
        _fail(spec_text, "missing @TIME (KIND[:TARGET]@TIME[+DURATION][:VALUE])")
    head, _, tail = text.partition("@")
    name, has_target, target_text = head.partition(":")
    kind = KINDS.get(name)
    if kind is None:
        _fail(spec_text, "unknown kind %r: one of %s (`exohil faults`)" % (name, ", ".join(KINDS)))
    when, has_value, value_text = tail.partition(":")
    time_text, has_duration, duration_text = when.partition("+")
    if not time_text:
        _fail(spec_text, "missing the time after @ (e.g. @3s)")
    target = _target(kind, target_text, spec_text) if has_target else None
    t_us = _time_us(time_text, "the time", spec_text)
    duration_us = _time_us(duration_text, "the duration", spec_text) if has_duration else None
    value = _value(kind, value_text, spec_text) if has_value else None
    try:
        return FaultSpec(name, target, t_us, duration_us, value)
    except FaultSpecError as exc:
        raise FaultSpecError(str(exc).replace(repr(name), repr(spec_text), 1)) from None


def as_spec(item) -> FaultSpec:
    """A FaultSpec from a spec string or a FaultSpec."""
    if isinstance(item, FaultSpec):
        return item
    return parse_spec(item)


def with_time(text: str, t_us: int) -> FaultSpec:
    """A spec written without its time (`KIND[:TARGET][+DURATION][:VALUE]`, e.g.
    `encoder-freeze:2`, `push:1+200ms:300N`) scheduled at t_us; a spec with its @TIME is
    parsed as it is. The kind says whether the field after KIND is a target or a value: a
    kind without a target takes it as its value, one without a value as its target, and
    one with both as its target when it reads as one (a drive 1..4, `controller`, an axis, a
    CAN id), as `parse_spec` would."""
    if not isinstance(text, str):
        raise FaultSpecError("a fault spec is a string, got %r" % (text,))
    text = text.strip()
    if "@" in text:
        return parse_spec(text)
    head, plus, tail = text.partition("+")
    name, _, rest = head.partition(":")
    kind = KINDS.get(name)
    if kind is None:
        _fail(text, "unknown kind %r: one of %s (`exohil faults`)" % (name, ", ".join(KINDS)))
    fields = rest.split(":") if rest else []
    target = []
    if (
        fields
        and kind.target != k.NONE
        and (kind.value == k.NO_VALUE or _reads_as_target(kind, fields[0]))
    ):
        target = [fields.pop(0)]
    when = format_time_us(t_us) + (plus + tail if plus else "")
    values = "".join(":" + v for v in fields)
    return parse_spec(":".join([name] + target) + "@" + when + values)


def _reads_as_target(kind, field: str) -> bool:
    try:
        _target(kind, field, field)
    except FaultSpecError:
        return False
    return True
