"""Sensor plausibility of each rod: stuck load cell, frozen encoder, torque, load cell vs torque.

Each drive reports two views of its rod: TPDO1 every cycle (encoder position, load cell
force) and TPDO2 every 10th cycle (its own velocity actual 0x606C and torque actual 0x6077,
firmware/cycle.py). A sensor that lies shows up as one view disagreeing with the other or
with what the controller commanded. `update(meas, commands)` advances the per-rod evidence
once a cycle; `fault()` returns (kind, rod) of the first implausible sensor or (NONE, -1).

- STUCK_LOAD_CELL: `stuck_cycles` fresh load cell readings in a row identical to the one
  before. The load cell has 0.5 N (5 dN) of noise, so two equal readings in a row happen
  about 6 % of the time and 24 in a row practically never (healthy maximum measured: see the
  report of issue 9); a stuck or disconnected cell repeats its value exactly.
- FROZEN_ENCODER: `frozen_cycles` fresh positions in a row all equal while a TPDO2 received
  during that run says the motor turns at `frozen_speed_inc_s` or more (a rod at 2 mm/s moves
  16 000 increments a second, about 33 per cycle: it cannot read the same increment twice).
- TORQUE: a fresh torque actual off each of the last three commands (the TPDO2 sample
  belongs to this SYNC or the one before, and the torque then in force was commanded one or
  two cycles earlier): further from command c than min(`torque_tolerance_permille`,
  |c| + `torque_floor_permille`). A motor producing torque of the opposite sign (runaway)
  differs by 2|c|, so it is found at the first TPDO2 once |c| exceeds the floor (10 per
  mille, 2.7 N at the rod), whatever the command's size: a fixed tolerance alone (100 per
  mille) missed a runaway held at low torque for as long as the loop took to wind it up
  (616 ms). A healthy drive's torque actual lies between 0 and the command (it lags, or the
  current or bus voltage limits it), never beyond |c| on the other side of it: on the
  healthy scenarios the distance never exceeded |c| (measured: at most |c| + 0 per mille).
  Below the floor a reversed torque is too small to move the rod against its friction (15
  mNm, 160 per mille) and cannot be told from rounding.
- LOAD_CELL_VS_TORQUE: the load cell against the force the motor's torque actual makes on
  the screw, F = T 2 pi eta / lead (RE 30 rated 94 mNm, 2 mm/rev, eta 0.9: 2.658 dN per per
  mille, rounded to 2658/1000), beyond `load_cell_tolerance_dN` on `load_cell_samples`
  TPDO2 samples in a row. The tolerance covers shaft friction (LuGre Fs 15 mNm = 42 N at the
  rod), the rotor's reflected inertia and the load cell's own bias; an offset larger than
  that is caught.

Units: positions inc, velocities inc/s, torque per mille of rated torque, force dN.
"""

from protocol import ids

N = ids.N_RODS

NONE = 0
STUCK_LOAD_CELL = 1
FROZEN_ENCODER = 2
TORQUE = 3
LOAD_CELL_VS_TORQUE = 4

# rod force per per mille of rated torque through the screw: 0.094 Nm x 2 pi x 0.9 / 2 mm
FORCE_DN_PER_PERMILLE_NUM = 2658
FORCE_DN_PER_PERMILLE_DEN = 1000


class Plausibility:
    """Per-rod evidence; config: a SupervisorConfig (the plausibility fields)."""

    def __init__(self, config):
        self.config = config
        self.same_force = [0] * N
        self.same_position = [0] * N
        self.run_speed_inc_s = [0] * N  # largest |velocity actual| seen in the position run
        self.force_off = [0] * N  # TPDO2 samples in a row with load cell != torque force
        self.torque_off = [0] * N
        self.force_error_dN = [0] * N  # last load cell - torque force, for the stop text
        self.torque_error_permille = [0] * N
        self._force = [0] * N
        self._position = [0] * N
        self._seen = [False] * N
        self.history = [[0] * N, [0] * N, [0] * N]  # last three commands, newest first
        self.kind = NONE
        self.rod = -1
        self._commands = 0

    def restart(self):
        """A run starts (or resumes): no evidence carried over, no commands yet."""
        for rod in range(N):
            self.same_force[rod] = 0
            self.same_position[rod] = 0
            self.run_speed_inc_s[rod] = 0
            self.force_off[rod] = 0
            self.torque_off[rod] = 0
            self._seen[rod] = False
        for h in self.history:
            for rod in range(N):
                h[rod] = 0
        self._commands = 0

    def record_commands(self, torques):
        """The torques that went on the bus this cycle (after the limits)."""
        oldest = self.history.pop()
        for rod in range(N):
            oldest[rod] = torques[rod]
        self.history.insert(0, oldest)
        if self._commands < 3:
            self._commands += 1

    def update(self, meas):
        """Advance the evidence with this cycle's measurements; returns the first fault kind."""
        c = self.config
        self.kind = NONE
        self.rod = -1
        for rod in range(N):
            if meas.fresh[rod]:
                force = meas.force_dN[rod]
                position = meas.position_inc[rod]
                if self._seen[rod]:
                    self.same_force[rod] = (
                        self.same_force[rod] + 1 if force == self._force[rod] else 0
                    )
                    if position == self._position[rod]:
                        self.same_position[rod] += 1
                    else:
                        self.same_position[rod] = 0
                        self.run_speed_inc_s[rod] = 0
                self._force[rod] = force
                self._position[rod] = position
                self._seen[rod] = True
            if meas.tpdo2_fresh[rod]:
                self._tpdo2(meas, rod)
            kind = self._judge(rod, c)
            if kind != NONE and self.kind == NONE:
                self.kind = kind
                self.rod = rod
        return self.kind

    def _tpdo2(self, meas, rod):
        speed = meas.velocity_actual_inc_s[rod]
        if speed < 0:
            speed = -speed
        if self.same_position[rod] > 0 and speed > self.run_speed_inc_s[rod]:
            self.run_speed_inc_s[rod] = speed
        actual = meas.torque_actual_permille[rod]
        if self._commands >= 3:
            tolerance = self.config.torque_tolerance_permille
            floor = self.config.torque_floor_permille
            best = -1
            near = False  # within some recent command's own allowance
            for h in self.history:
                command = h[rod]
                d = actual - command
                if d < 0:
                    d = -d
                if best < 0 or d < best:
                    best = d
                allowed = command if command >= 0 else -command
                allowed += floor
                if allowed > tolerance:
                    allowed = tolerance
                if d <= allowed:
                    near = True
            self.torque_error_permille[rod] = best
            self.torque_off[rod] = 0 if near else self.torque_off[rod] + 1
        force_dN = (
            actual * FORCE_DN_PER_PERMILLE_NUM + (FORCE_DN_PER_PERMILLE_DEN >> 1)
        ) // FORCE_DN_PER_PERMILLE_DEN
        error = meas.force_dN[rod] - force_dN
        self.force_error_dN[rod] = error
        if (
            error > self.config.load_cell_tolerance_dN
            or error < -self.config.load_cell_tolerance_dN
        ):
            self.force_off[rod] += 1
        else:
            self.force_off[rod] = 0

    def _judge(self, rod, c):
        if self.torque_off[rod] >= c.torque_samples:
            return TORQUE
        if (
            self.same_position[rod] >= c.frozen_cycles
            and self.run_speed_inc_s[rod] >= c.frozen_speed_inc_s
        ):
            return FROZEN_ENCODER
        if self.same_force[rod] >= c.stuck_cycles:
            return STUCK_LOAD_CELL
        if self.force_off[rod] >= c.load_cell_samples:
            return LOAD_CELL_VS_TORQUE
        return NONE
