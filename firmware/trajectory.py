"""Rod-space trajectory: a sequence of minimum-jerk moves, in integers.

Each rod follows its own list of moves (duration_us, target_um). A move from x0 to x1
over T follows x0 + (x1 - x0) s(tau), tau = t / T, with the minimum-jerk profile
s = 10 tau^3 - 15 tau^4 + 6 tau^5, which starts and ends at rest with zero acceleration:
a smooth start from rest. The sequence starts from the rod's measured position (so
enabling never makes a step) and holds the last target once it is done; it repeats if
`repeat` is set.

Formats: tau, s, ds/dtau and d2s/dtau2 in Q28 (|d2s/dtau2| <= 5.78 fits int32 in Q28);
outputs are position in um, velocity in um/s and acceleration in um/s^2, each rounded half
up. Products are formed in 64-bit intermediates and rescaled at once. Error against the
float profile: s within 8 LSB, ds/dtau within 32 LSB, d2s/dtau2 within 64 LSB (Q28:
the integer factors 30 and 60 multiply one rounding each); position within 1 um, velocity
within 1 um/s, acceleration within 2 um/s^2 (tests/firmware/test_trajectory.py).

Posture-space rehabilitation motions (the paper's eqs 70-73) feed rod references through the
inverse kinematics; this module is the rod-space generator used by the parallel baseline.
"""

from firmware.int32 import sat32
from firmware.timebase import ticks_diff

Q = 28
ONE_Q28 = 1 << Q
HALF_Q28 = 1 << (Q - 1)
US_PER_S = 1000000


def _mul(a, b):
    return (a * b + HALF_Q28) >> Q


def min_jerk_q28(tau_q28):
    """(s, ds/dtau, d2s/dtau2) in Q28 for tau in [0, 1] (Q28)."""
    t = tau_q28
    t2 = _mul(t, t)
    t3 = _mul(t2, t)
    one_minus = ONE_Q28 - t
    # s = t^3 (10 - 15 t + 6 t^2)
    s = _mul(t3, 10 * ONE_Q28 - 15 * t + 6 * t2)
    # ds = 30 t^2 (1 - t)^2
    ds = 30 * _mul(t2, _mul(one_minus, one_minus))
    # d2s = 60 t (1 - t)(1 - 2 t)
    d2s = 60 * _mul(_mul(t, one_minus), ONE_Q28 - 2 * t)
    return s, ds, d2s


class MoveSequence:
    """Moves of one rod: a tuple of (duration_us, target_um); immutable configuration."""

    def __init__(self, moves, repeat=False):
        for duration_us, _target in moves:
            if duration_us <= 0:
                raise ValueError("move durations must be positive")
        self.moves = tuple(moves)
        self.repeat = repeat
        total = 0
        for duration_us, _target in self.moves:
            total += duration_us
        self.total_us = total


class RodTrajectory:
    """State of one rod's trajectory: where the current move started and when."""

    def __init__(self, sequence):
        self.sequence = sequence
        self.start_um = 0
        self.started = False
        self.t0_us = 0

    def start(self, now_us, position_um):
        self.start_um = position_um
        self.t0_us = now_us
        self.started = True

    def evaluate(self, now_us):
        """(position_um, velocity_um_s, acceleration_um_s2) at now_us."""
        if not self.started:
            return self.start_um, 0, 0
        moves = self.sequence.moves
        t_us = ticks_diff(now_us, self.t0_us)  # stamps of the wrapping timebase
        if t_us < 0:
            t_us = 0
        x0 = self.start_um
        if self.sequence.repeat and self.sequence.total_us > 0 and len(moves) > 0:
            laps = t_us // self.sequence.total_us
            if laps > 0:
                # every lap after the first starts from the last target
                x0 = moves[len(moves) - 1][1]
                t_us -= laps * self.sequence.total_us
        for duration_us, target_um in moves:
            if t_us < duration_us:
                return _move_at(x0, target_um, duration_us, t_us)
            t_us -= duration_us
            x0 = target_um
        return x0, 0, 0


class RodMoves:
    """Reference description for the controller: one MoveSequence per rod (immutable)."""

    def __init__(self, sequences):
        self.sequences = tuple(sequences)

    def new(self):
        return RodMovesReference(self)


class RodMovesReference:
    """The four rods' references, with the interface every reference source has:
    start(now_us, positions_um) and evaluate(now_us) -> (pos_um, vel_um_s, acc_um_s2),
    each a list with one value per rod."""

    def __init__(self, spec):
        self.rods = [RodTrajectory(seq) for seq in spec.sequences]

    def start(self, now_us, positions_um):
        for rod in range(len(self.rods)):
            self.rods[rod].start(now_us, positions_um[rod])

    def evaluate(self, now_us):
        pos = []
        vel = []
        acc = []
        for trajectory in self.rods:
            p, v, a = trajectory.evaluate(now_us)
            pos.append(p)
            vel.append(v)
            acc.append(a)
        return pos, vel, acc


def _move_at(x0_um, x1_um, duration_us, t_us):
    delta_um = x1_um - x0_um
    tau_q28 = (t_us << Q) // duration_us
    s, ds, d2s = min_jerk_q28(tau_q28)
    pos_um = x0_um + ((delta_um * s + HALF_Q28) >> Q)
    # v = delta * ds / T, a = delta * d2s / T^2 (T in s): scale by 1e6 / T_us
    vel_um_s = ((delta_um * ds // duration_us) * US_PER_S + HALF_Q28) >> Q
    # divide before each x 1e6 so that every intermediate stays within 64 bits (< 2^62)
    acc = (delta_um * d2s // duration_us) * US_PER_S // duration_us * US_PER_S
    acc_um_s2 = (acc + HALF_Q28) >> Q
    return sat32(pos_um), sat32(vel_um_s), sat32(acc_um_s2)
