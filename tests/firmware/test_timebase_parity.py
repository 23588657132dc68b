"""The wrapping timebase on MicroPython: the same stamps and differences as on CPython, and
a recorded controller run replayed there with its clock just before a wrap gives the same
frames, bit for bit, as the run itself (the controller is blind to where its timer starts).
"""

import pytest
from mpy_parity import assert_parity
from test_controller_parity import MICROPYTHON, _record, replay_on_micropython

from hostsim.scenario import rod_exercise

EDGES = [0, 1 << 31, 1 << 32, 3 << 32]
STAMPS = [e + d for e in EDGES for d in (-2_000_001, -1, 0, 1, 1999, 2_000_000)]


def test_ticks_parity():
    assert_parity("firmware.timebase:ticks_us", [(t,) for t in STAMPS + [-5, 10**15]])
    deltas = [0, 1, -1, 2000, -2000, (1 << 31) - 1, -(1 << 31)]
    stamps = [(t + (1 << 31)) % (1 << 32) - (1 << 31) for t in STAMPS]
    assert_parity("firmware.timebase:ticks_add", [(t, d) for t in stamps for d in deltas])
    assert_parity("firmware.timebase:ticks_diff", [(a, b) for a in stamps for b in stamps])


@pytest.mark.timeout(300)
@pytest.mark.skipif(MICROPYTHON is None, reason="micropython binary not installed")
@pytest.mark.parametrize("edge", [1 << 31, 1 << 32], ids=["int32", "timer"])
def test_a_replay_across_the_wrap_on_micropython_gives_the_recorded_frames(tmp_path, edge):
    spec, outputs = _record(rod_exercise(), 0.6)
    offset = edge - 300_000  # the replayed controller's timer wraps 0.3 s into the run
    for event in spec["events"]:
        event[1] += offset
    replayed = replay_on_micropython(tmp_path, spec)
    assert outputs[-1][1] == 2  # the recording reached RUN
    assert replayed == outputs
