"""Fault specs: every kind parses from its documented example, malformed specs say what is
wrong in one line, and text -> spec -> text is the identity on canonical text."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hostsim.faults import (
    KINDS,
    FaultSpec,
    FaultSpecError,
    format_time_us,
    parse_spec,
    with_time,
)
from hostsim.faults import kinds as k

ISSUE_EXAMPLES = {  # the issue's own examples, with what they must mean
    "drop:0x182@3s+300ms": ("drop", "0x182", 3_000_000, 300_000, None),
    "encoder-freeze:3@4s": ("encoder-freeze", 3, 4_000_000, None, None),
    "runaway:1@3s": ("runaway", 1, 3_000_000, None, None),
    "heartbeat-stop:4@2s": ("heartbeat-stop", 4, 2_000_000, None, None),
    "push:2@3s+500ms:400N": ("push", 2, 3_000_000, 500_000, 400.0),
    "bus-off:2@5s": ("bus-off", 2, 5_000_000, None, None),
    "controller-crash@4s": ("controller-crash", None, 4_000_000, None, None),
}


@pytest.mark.parametrize("text", sorted(ISSUE_EXAMPLES))
def test_the_issue_examples_mean_what_they_say(text):
    spec = parse_spec(text)
    assert (spec.kind, spec.target, spec.t_us, spec.duration_us, spec.value) == ISSUE_EXAMPLES[text]
    assert spec.text == text


@pytest.mark.parametrize("name", sorted(KINDS))
def test_every_kind_parses_its_example_and_has_a_syntax(name):
    kind = KINDS[name]
    spec = parse_spec(kind.example)
    assert spec.kind == name
    assert spec.text == kind.example
    assert kind.syntax().startswith(name)
    assert set(kind.as_dict()) == {
        "kind",
        "syntax",
        "target",
        "value",
        "duration",
        "example",
        "description",
    }


def test_values_and_targets_in_their_units():
    assert parse_spec("delay:controller@1s:10ms").value == 10_000
    assert parse_spec("delay:2@250us+1.5s:300us").duration_us == 1_500_000
    assert parse_spec("corrupt:0x2A1@1s:0.25").value == 0.25
    assert parse_spec("corrupt:0x2A1@1s:0.25").target == "0x2a1"
    assert parse_spec("corrupt:0x2A1@1s:0.25").can_id == 0x2A1
    assert parse_spec("corrupt:0x2A1@1s").value is None  # every frame
    assert parse_spec("drop:2@1s:1").value is None  # 1 is the default, written without
    assert parse_spec("encoder-jump:2@1s:-2.5mm").value == -2.5
    assert parse_spec("push-trunk:y@1s:-40Nm").target == "y"
    assert parse_spec("overrun:controller@1s:10ms") == parse_spec("overrun@1s:10ms")
    assert parse_spec("heartbeat-stop:controller@1s").node == "controller"
    assert parse_spec("sync-loss@1.5s+20ms").end_us == 1_520_000
    assert parse_spec("error-frames@0ms+5ms").t_us == 0


MALFORMED = {
    "drop@3s": "drop needs a target",
    "drop:5@3s": "drop target must be a sending node",
    "drop:0x800@3s": "beyond 11 bits",
    "power-loss:controller@3s": "power-loss target must be a drive: 1..4",
    "push-trunk:w@1s:4Nm": "push-trunk target must be a trunk axis",
    "wobble:1@3s": "unknown kind 'wobble'",
    "runaway:1": "missing @TIME",
    "runaway:1@": "missing the time after @",
    "runaway:1@3": "needs a unit: s, ms or us",
    "runaway:1@3h": "has unit 'h'",
    "runaway:1@1.0000005s": "not a whole number of microseconds",
    "runaway:1@-1s": "the time must be 0 us .. a week",
    "runaway:1@1s+0ms": "the duration must be positive",
    "runaway:1@1s:5N": "runaway takes no value",
    "push:2@3s": "push needs a value",
    "push:2@3s:400": "needs the unit N",
    "push:2@3s:400kg": "needs the unit N",
    "push:2@3s:1e3N": "is not a force in N",
    "push:2@3s:200000N": "within +-100000 N",
    "encoder-jump:2@3s:5N": "needs the unit mm",
    "corrupt:2@3s:2": "the probability must be in (0, 1]",
    "corrupt:2@3s:0": "the probability must be in (0, 1]",
    "corrupt:2@3s:0.5N": "a probability: a bare number",
    "delay:2@3s": "delay needs a value",
    "delay:2@3s:20s": "a time of 1 us .. 10 s",
    "controller-crash@4s+1s": "controller-crash takes no duration",
    "overrun@4s+1s:10ms": "overrun takes no duration",
    "error-frames@1s": "error-frames needs a duration",
    "sync-loss:1@1s": "sync-loss takes no target",
}


@pytest.mark.parametrize("text", sorted(MALFORMED))
def test_a_malformed_spec_says_what_is_wrong_in_one_line(text):
    with pytest.raises(FaultSpecError) as info:
        parse_spec(text)
    message = str(info.value)
    assert MALFORMED[text] in message
    assert message.startswith("fault spec %r: " % text)
    assert "\n" not in message


def test_a_spec_built_directly_is_checked_like_a_parsed_one():
    assert FaultSpec("push", 2, 3_000_000, 500_000, 400) == parse_spec("push:2@3s+500ms:400N")
    with pytest.raises(FaultSpecError, match="push needs a value"):
        FaultSpec("push", 2, 3_000_000)
    with pytest.raises(FaultSpecError, match="whole us"):
        FaultSpec("runaway", 1, 1.5)
    with pytest.raises(FaultSpecError, match="unknown kind"):
        FaultSpec("nope", 1, 0)
    spec = parse_spec("runaway:1@3s")
    with pytest.raises(AttributeError):
        spec.t_us = 0  # frozen


# -- round trip -------------------------------------------------------------------------------
_times = st.integers(0, 10 * 3600 * 1_000_000)
_durations = st.none() | st.integers(1, 3600 * 1_000_000)
_decimals = st.decimals(-99999, 99999, places=3, allow_nan=False, allow_infinity=False).map(float)


@st.composite
def specs(draw):
    name = draw(st.sampled_from(sorted(KINDS)))
    kind = KINDS[name]
    targets = {
        k.FRAMES: st.sampled_from([1, 2, 3, 4, "controller"])
        | st.integers(0, 0x7FF).map(lambda i: "0x%03x" % i),
        k.NODE: st.sampled_from([1, 2, 3, 4, "controller"]),
        k.DRIVE: st.sampled_from([1, 2, 3, 4]),
        k.AXIS: st.sampled_from(["x", "y", "z"]),
        k.CONTROLLER: st.just(None),
        k.NONE: st.just(None),
    }
    values = {
        k.NO_VALUE: st.just(None),
        k.PROBABILITY: st.none() | st.floats(1e-6, 1.0),
        k.TIME_US: st.integers(1, 10_000_000),
        k.FORCE_N: _decimals,
        k.LENGTH_MM: st.floats(-1000, 1000),
        k.MOMENT_NM: _decimals.map(lambda v: v / 10),
    }
    duration = {
        k.OPTIONAL: _durations,
        k.REQUIRED: st.integers(1, 3600 * 1_000_000),
        k.FORBIDDEN: st.just(None),
    }[kind.duration]
    return FaultSpec(
        name,
        draw(targets[kind.target]),
        draw(_times),
        draw(duration),
        draw(values[kind.value]),
    )


@given(specs())
def test_spec_text_spec_round_trip(spec):
    text = spec.text
    again = parse_spec(text)
    assert again == spec
    assert again.text == text


@given(st.integers(0, 7 * 24 * 3600 * 1_000_000))
def test_time_text_round_trip(t_us):
    assert parse_spec("sync-loss@" + format_time_us(t_us)).t_us == t_us


@pytest.mark.parametrize(
    "text, expected",
    [
        ("encoder-freeze:2", "encoder-freeze:2@1.5s"),
        ("push:1+200ms:300N", "push:1@1.5s+200ms:300N"),
        ("encoder-jump:3:-5mm", "encoder-jump:3@1.5s:-5mm"),
        ("overrun:10ms", "overrun@1.5s:10ms"),  # no target: the field is the value
        ("drop:0x182+50ms:0.5", "drop:0x182@1.5s+50ms:0.5"),
        ("controller-crash", "controller-crash@1.5s"),
        ("push-trunk:y:30Nm", "push-trunk:y@1.5s:30Nm"),
        ("runaway:4@2s", "runaway:4@2s"),  # a time given is kept
    ],
)
def test_a_spec_without_its_time_is_scheduled_at_the_given_one(text, expected):
    assert with_time(text, 1_500_000).text == expected


@given(st.sampled_from(sorted(KINDS)), st.integers(0, 10**9))
def test_every_example_without_its_time_comes_back_at_the_new_one(name, t_us):
    spec = parse_spec(KINDS[name].example)
    head, _, tail = spec.text.partition("@")
    when, plus, rest = tail.partition("+")
    _, colon, value = when.partition(":")
    untimed = head + (plus + rest if plus else "") + (colon + value if colon else "")
    again = with_time(untimed, t_us)
    assert again == FaultSpec(spec.kind, spec.target, t_us, spec.duration_us, spec.value)


def test_with_time_refuses_what_parse_spec_refuses():
    for text in ("nonsense:2", "push:9:300N", "overrun:7", "drop:0.5"):  # drop needs a target
        with pytest.raises(FaultSpecError):
            with_time(text, 0)
