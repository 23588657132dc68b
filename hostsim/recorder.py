"""Probes: host-side observers of a run, and the built-in per-cycle recorder.

A probe is any object with some of these methods (a runner calls those it has):
  on_frame(frame, now_us, sender)   every frame the bus delivers (after the plant reached
                                    now_us, so plant read-outs belong to that instant)
  on_control(node)                  after each control cycle of a controller node
Plain callables given to `add_listener` are frame probes.

`Recorder` is the probe behind a run's result: SYNC times, the plant's rod lengths and
platform posture at each SYNC (the instant the drives sample), and per control cycle the
firmware's rod references, reference posture and whether it was tracking. The posture error
is the rotation angle between the platform and the firmware's reference posture, at the
same SYNC instant, over the cycles that tracked.

Units: time us, lengths um, angles rad in arrays (deg in the summaries), EMCY codes as sent.

The arrays start at INITIAL_CYCLES rows (or the run's length, if shorter) and double when
full, so memory follows the simulated time (122 bytes per cycle) instead of the duration
asked for: a week-long run no longer reserves its whole record at the start.
"""

import math
from dataclasses import dataclass

import numpy as np

from hostsim.rigid_body import rotation_angles
from protocol import emcy, emcy_names, ids


@dataclass
class Fault:
    time_s: float
    source: str
    code: int
    text: str

    def as_dict(self) -> dict:
        return {
            "time_s": self.time_s,
            "source": self.source,
            "code": self.code,
            "text": self.text,
        }


INITIAL_CYCLES = 8192  # 1 MB


class Recorder:
    def __init__(self, plant, n_cycles_hint: int):
        self.plant = plant
        self.has_posture = hasattr(plant, "posture_rad")
        n = max(16, min(n_cycles_hint, INITIAL_CYCLES) + 4)
        self.sync_us = np.zeros(n, dtype=np.int64)
        self.truth_um = np.zeros((n, 4))
        self.platform_rad = np.zeros((n, 3))
        self.ref_um = np.zeros((n, 4))
        self.ref_posture_urad = np.zeros((n, 3))
        self.has_ref_posture = np.zeros(n, dtype=bool)
        self.tracking = np.zeros(n, dtype=bool)
        self.n_sync = 0
        self.faults: list[Fault] = []

    def nbytes(self) -> int:
        """Memory held by the per-cycle arrays."""
        return sum(getattr(self, name).nbytes for name in self._ARRAYS)

    _ARRAYS = (
        "sync_us",
        "truth_um",
        "platform_rad",
        "ref_um",
        "ref_posture_urad",
        "has_ref_posture",
        "tracking",
    )

    def _grow(self) -> None:
        for name in self._ARRAYS:
            a = getattr(self, name)
            setattr(self, name, np.concatenate([a, np.zeros_like(a)]))

    def on_frame(self, frame, now_us: int, _sender: int) -> None:
        if frame.can_id == ids.SYNC:
            if self.n_sync >= len(self.sync_us):
                self._grow()
            plant = self.plant
            plant.advance_to(now_us)
            k = self.n_sync
            self.sync_us[k] = now_us
            for rod in range(4):
                self.truth_um[k, rod] = plant.rod_length_m(rod) * 1e6
            if self.has_posture:
                self.platform_rad[k] = plant.posture_rad()
            self.n_sync += 1
        elif ids.EMCY_BASE < frame.can_id <= ids.EMCY_BASE + 0x7F:
            parsed = emcy.parse_emcy(frame)
            if parsed is not None and parsed[0] != emcy.NO_ERROR:
                code = parsed[0]
                node = frame.can_id - ids.EMCY_BASE
                self.faults.append(
                    Fault(
                        now_us / 1e6,
                        "node %d" % node,
                        code,
                        emcy_names.CODE_NAMES.get(code, "EMCY"),
                    )
                )

    def on_control(self, node) -> None:
        cycle = node.cycle_index()
        if cycle < 0:
            return
        while cycle >= len(self.ref_um):
            self._grow()
        tracking = node.tracking()
        self.tracking[cycle] = tracking
        if tracking:
            self.ref_um[cycle] = node.reference_rods_um()
            posture = node.reference_posture_urad()
            if posture is not None:
                self.ref_posture_urad[cycle] = posture
                self.has_ref_posture[cycle] = True

    # -- summaries ---------------------------------------------------------------------
    def tracked(self, n_cycles: int) -> np.ndarray:
        return self.tracking[:n_cycles]

    def rod_errors_mm(self, n_cycles: int) -> np.ndarray:
        """(reference - plant) rod length per tracked cycle, mm."""
        tracking = self.tracked(n_cycles)
        return (self.ref_um[:n_cycles][tracking] - self.truth_um[:n_cycles][tracking]) * 1e-3

    def posture_errors_rad(self, n_cycles: int) -> np.ndarray:
        """Rotation angle platform vs reference posture per tracked posture cycle."""
        if not self.has_posture:
            return np.zeros(0)
        use = self.tracked(n_cycles) & self.has_ref_posture[:n_cycles]
        return rotation_angles(
            self.platform_rad[:n_cycles][use], self.ref_posture_urad[:n_cycles][use] * 1e-6
        )

    def reference_posture_deg(self, n_cycles: int) -> dict | None:
        """Extremes of the firmware's reference posture (posture-space references only)."""
        use = self.tracked(n_cycles) & self.has_ref_posture[:n_cycles]
        if not use.any():
            return None
        post = self.ref_posture_urad[:n_cycles][use]
        return {
            "min_deg": [math.degrees(v * 1e-6) for v in post.min(axis=0)],
            "max_deg": [math.degrees(v * 1e-6) for v in post.max(axis=0)],
        }
