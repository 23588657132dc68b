"""The data that flows through one control cycle: what was measured, what is wanted.

`RodMeasurements` is the measure phase's output for all four rods: the position from the
rod's TPDO1 of this cycle, a velocity estimate, the rod force, whether the TPDO1 was fresh,
and the drive's CiA 402 state. `RodReferences` is the reference phase's output: each rod's
reference position, velocity and acceleration in encoder units. Trackers and the supervisor
read both; nothing here decides anything.

Velocity estimate: the backward difference of the last two fresh samples,
(x_k - x_j) * 10^6 // (t_k - t_j) (floor; both times are SYNC instants, so t_k - t_j is a
whole number of cycles, longer when samples were stale), saturated to int32; after
FORGET_SAMPLE_CYCLES stale cycles the old sample is dropped and the velocity kept. A stale rod
keeps its last position and velocity: trackers see it through `fresh`.

Units: positions pos_inc (encoder increments), velocities inc/s, accelerations inc/s^2,
rod force force_dN (0.1 N, compression positive), references also in um (ref_um), time in
integer microseconds. The supervisor also reads each rod's run of stale cycles, the age
of its drive's last heartbeat at the SYNC (heartbeat_age_us, -1: none heard yet), and the
drive's own velocity and torque actual from its TPDO2 (every 10th SYNC; `tpdo2_fresh` marks
the cycle that first sees a new one, which was latched at this SYNC or the one before:
TPDO2 queue behind the TPDO1s).

Time: sample and heartbeat instants are stamps of the wrapping 32-bit timebase
(firmware/timebase.py) and are compared only through ticks_diff. The heartbeat age is set
from the stamp when a new heartbeat has come and otherwise grows by the time between
samples, saturated, so that it stays right however long a drive stays silent (a stamp
compared directly would wrap after 35.8 min and look fresh again).
"""

from firmware.int32 import INT32_MAX, sat32
from firmware.timebase import ticks_diff
from protocol import cia402, ids, units

N = ids.N_RODS
US_PER_S = 1000000
# After this many stale cycles in a row a rod's last sample is no base for a velocity: at
# most 1000 s (cycles up to 1 s), well inside the 35.8 min a stamp difference holds
FORGET_SAMPLE_CYCLES = 1000
STALE_CYCLES_MAX = 0x3FFFFFFF  # the stale run saturates (int32 for ever)


def um_to_inc_rate(value_um):
    """A rate or length difference in um(/s, /s^2) as increments, rounded half up (also the
    supervisor's lengths measured from the stroke's start)."""
    return (value_um * units.UM_PER_INC_DEN + (units.UM_PER_INC_NUM >> 1)) // units.UM_PER_INC_NUM


class RodMeasurements:
    def __init__(self):
        self.sample_us = -1
        self.position_inc = [0] * N
        self.velocity_inc_s = [0] * N
        self.force_dN = [0] * N
        self.fresh = [False] * N
        self.stale_cycles = [0] * N  # cycles in a row without a fresh TPDO1
        self.heartbeat_us = [-1] * N  # when each drive's last heartbeat arrived (a stamp)
        self.heartbeat_age_us = [-1] * N  # its age at the SYNC, >= 0; -1: none heard yet
        self.state = [cia402.UNKNOWN] * N
        # TPDO2 (every 10th SYNC): the drive's own velocity actual 0x606C (inc/s) and torque
        # actual 0x6077 (per mille); tpdo2_fresh: one came for this cycle's SYNC
        self.velocity_actual_inc_s = [0] * N
        self.torque_actual_permille = [0] * N
        self.tpdo2_fresh = [False] * N
        self._tpdo2_cycle = [-1] * N
        self.n_fresh = 0
        self._last_sample_us = [0] * N
        self._has_sample = [False] * N
        self._age_us = [0] * N  # signed: a heartbeat after the SYNC is "younger" than it
        self._heartbeat_seen = [0] * N  # the master's heartbeat count at the last update
        self._heard = [False] * N
        self._has_update = False

    def update(self, master, sample_us):
        """Take this cycle's feedback (sampled at the SYNC at sample_us) from the CANopen
        master; returns the number of stale rods."""
        elapsed_us = ticks_diff(sample_us, self.sample_us) if self._has_update else 0
        self._has_update = True
        self.sample_us = sample_us
        cycle = master.cycle
        n_fresh = 0
        for rod in range(N):
            link = master.drives[rod]
            self.state[rod] = link.state
            self._heartbeat_age(rod, link, sample_us, elapsed_us)
            # a TPDO2 queues behind the four TPDO1 (lower priority), so it usually lands
            # after this cycle's control ran: a sample is new when its SYNC is new
            fresh2 = link.tpdo2_cycle != self._tpdo2_cycle[rod]
            self.tpdo2_fresh[rod] = fresh2
            if fresh2:
                self._tpdo2_cycle[rod] = link.tpdo2_cycle
                self.velocity_actual_inc_s[rod] = link.velocity_actual_inc_s
                self.torque_actual_permille[rod] = link.torque_actual_permille
            if link.tpdo1_cycle != cycle:
                self.fresh[rod] = False
                stale = self.stale_cycles[rod]
                if stale < STALE_CYCLES_MAX:
                    self.stale_cycles[rod] = stale + 1
                if stale >= FORGET_SAMPLE_CYCLES:
                    self._has_sample[rod] = False  # too old to difference against
                continue
            self.stale_cycles[rod] = 0
            dt_us = ticks_diff(sample_us, self._last_sample_us[rod])
            if self._has_sample[rod] and dt_us > 0:
                self.velocity_inc_s[rod] = sat32(
                    (link.position_inc - self.position_inc[rod]) * US_PER_S // dt_us
                )
            self.position_inc[rod] = link.position_inc
            self.force_dN[rod] = link.force_dN
            self._last_sample_us[rod] = sample_us
            self._has_sample[rod] = True
            self.fresh[rod] = True
            n_fresh += 1
        self.n_fresh = n_fresh
        return N - n_fresh

    def _heartbeat_age(self, rod, link, sample_us, elapsed_us):
        if link.heartbeat_count != self._heartbeat_seen[rod]:
            # a new heartbeat: its age from its stamp (negative when it came after the SYNC)
            self._heartbeat_seen[rod] = link.heartbeat_count
            self._heard[rod] = True
            self.heartbeat_us[rod] = link.heartbeat_us
            age_us = ticks_diff(sample_us, link.heartbeat_us)
        elif not self._heard[rod]:
            return  # none heard yet
        else:
            age_us = self._age_us[rod] + elapsed_us
            if age_us > INT32_MAX:
                age_us = INT32_MAX
        self._age_us[rod] = age_us
        self.heartbeat_age_us[rod] = age_us if age_us > 0 else 0

    def restart(self, master):
        """A run starts: positions as last received, velocities from rest."""
        for rod in range(N):
            self.position_inc[rod] = master.drives[rod].position_inc
            self.velocity_inc_s[rod] = 0


class RodReferences:
    def __init__(self):
        self.ref_um = [0] * N
        self.ref_inc = [0] * N
        self.vref_inc_s = [0] * N
        self.aref_inc_s2 = [0] * N

    def set_from_um(self, pos_um, vel_um_s, acc_um_s2):
        """Store a reference source's output (um, um/s, um/s^2) in encoder units."""
        for rod in range(N):
            self.ref_um[rod] = pos_um[rod]
            self.ref_inc[rod] = units.rod_length_um_to_inc(pos_um[rod])
            self.vref_inc_s[rod] = um_to_inc_rate(vel_um_s[rod])
            self.aref_inc_s2[rod] = um_to_inc_rate(acc_um_s2[rod])
