"""Random numbers drawn in batches (response delays, load-cell noise) are the numbers scalar
draws give: the same streams, so the same runs."""

import numpy as np


def test_batched_draws_are_the_scalar_draws():
    from hostsim.drive.sensors import NOISE_BATCH, LoadCell
    from hostsim.system import NodeSlot

    slot = NodeSlot(None, "drives", (80, 120), np.random.default_rng(3))
    scalar = np.random.default_rng(3)
    assert [slot.response_delay_us() for _ in range(200)] == [
        int(scalar.integers(80, 121)) for _ in range(200)
    ]
    cell = LoadCell(np.random.default_rng(4), 0.5, 2.0)
    scalar = np.random.default_rng(4)
    bias = 2.0 * float(scalar.standard_normal())
    readings = [cell.read(100.0) for _ in range(3 * NOISE_BATCH)]
    expected = [
        round((100.0 + bias + 0.5 * scalar.standard_normal()) * 10) for _ in range(3 * NOISE_BATCH)
    ]
    assert readings == expected
