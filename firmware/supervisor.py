"""The supervisor: the checks before the controller acts and the limits after it.

It sits in two slots of the control pipeline (firmware/controller.py): `check(meas)` runs
after the measure phase and before any reference or tracker, and may stop the run;
`limit(torques, meas)` runs after the tracker and bounds every command that goes on the bus.
A stop latches: its code and rod stay until `clear()`, which the controller calls only on
an explicit operator reset. Latched stops (codes below) and the non-latching limit flags of
`limit` (`limited`, `walled`: a command was shaped, nothing is wrong) are kept apart.

Checks of a running cycle, in this order (the first that fires is latched), each on the
measurements of this cycle, so each detects within one cycle of the TPDO1 that shows it:
- STOP_OVERRUN: `overrun_limit` control cycles in a row were skipped because the step ran
  late (a SYNC fell due while the previous cycle's control was pending); not a rod's fault
  (stop_rod -1).
- STOP_LOST_FEEDBACK: a rod's TPDO1 missing at the deadline for `stale_limit_cycles`
  cycles in a row (detection time stale_limit_cycles x cycle), or a drive's heartbeat older
  than `heartbeat_timeout_us` at the SYNC (0: no heartbeats configured, no check).
- STOP_DRIVE_NOT_ENABLED: a drive's last statusword shows it outside OPERATION ENABLED
  while the controller runs (a drive fault, a quick stop of its own, lost power).
- STOP_SENSOR_JUMP: between two fresh samples the position moved faster than the actuator
  can (`max_physical_speed_inc_s`, the motor's no-load speed through the screw): the
  encoder, not the rod, jumped.
- STOP_OVER_STROKE: a rod outside the hard stroke [hard_min_inc, hard_max_inc].
- STOP_ROD_SPEED: a rod's velocity estimate beyond `rod_speed_limit_inc_s`.
- STOP_ROD_FORCE: a rod's load cell beyond `rod_force_limit_dN` (either sign).
While the drives are enabled (`check_enabling`):
- STOP_DRIVE_FAULT: a fresh statusword shows a drive in FAULT: it faulted, or it refused
  the fault reset of an operator reset because the cause persists. The controller goes
  back to STOPPED, so the operator can reset again once the cause is gone (a refused reset
  is used up, never retried by itself).
Limits (`limit`), never latching:
- the commanded torque to +-torque_limit_permille, whatever the tracker asked for;
- soft stroke walls: within `soft_zone_inc` of a hard stroke limit, torque that drives the
  rod further out is scaled down linearly, to zero at the limit; torque back inwards is free.

Reaction: every latched stop is a quick stop of all drives (the controller's STOPPED
phase), which the drives execute as configured in 0x605A: brake along 0x6085, then disable
(IEC 60204-1 category 1). Category 0 (immediate torque off) would let the wearer's trunk
drop, so no hazard here uses it; per-hazard categories come with the next supervisor step.

Stop codes are small integers (cheap to store and send); `STOP_TEXT` is the table of their
descriptions and `STOP_EMCY` their EMCY codes (protocol/emcy.py: 0xFF0x from the
controller's supervisor); the controller composes the operator's text from code, rod and
details. Units: positions pos_inc, velocities inc/s, force dN (0.1 N), torque in per
mille of rated torque, time us.
"""

from firmware.cycle import um_to_inc_rate as um_to_inc
from firmware.int32 import clamp
from protocol import cia402, contract, emcy, ids, units

N = ids.N_RODS

STOP_NONE = 0
STOP_DRIVE_NOT_ENABLED = 1
STOP_SDO_SETUP_FAILED = 2
STOP_DRIVE_FAULT = 3
STOP_LOST_FEEDBACK = 4
STOP_SENSOR_JUMP = 5
STOP_OVER_STROKE = 6
STOP_ROD_SPEED = 7
STOP_ROD_FORCE = 8
STOP_OVERRUN = 9

STOP_TEXT = {
    STOP_NONE: "no stop",
    STOP_DRIVE_NOT_ENABLED: "drive left OPERATION ENABLED",
    STOP_SDO_SETUP_FAILED: "SDO set-up of a drive failed",
    STOP_DRIVE_FAULT: "drive in FAULT while enabling",
    STOP_LOST_FEEDBACK: "feedback lost (TPDO1 or heartbeat missing)",
    STOP_SENSOR_JUMP: "position sensor implausible (jump)",
    STOP_OVER_STROKE: "rod beyond its hard stroke limit",
    STOP_ROD_SPEED: "rod faster than its speed limit",
    STOP_ROD_FORCE: "rod force beyond its limit",
    STOP_OVERRUN: "control step overrun (cycles skipped in a row)",
}

STOP_EMCY = {
    STOP_DRIVE_NOT_ENABLED: emcy.SUP_DRIVE_FAULT,
    STOP_DRIVE_FAULT: emcy.SUP_DRIVE_FAULT,
    STOP_LOST_FEEDBACK: emcy.SUP_LOST_COMMUNICATION,
    STOP_SENSOR_JUMP: emcy.SUP_SENSOR_FAULT,
    STOP_OVER_STROKE: emcy.SUP_OVER_STROKE,
    STOP_ROD_SPEED: emcy.SUP_ROD_SPEED,
    STOP_ROD_FORCE: emcy.SUP_ROD_FORCE,
    STOP_OVERRUN: emcy.SUP_STEP_OVERRUN,
}


# Defaults (configuration: a therapist or integrator sets them per wearer and device)
HARD_MARGIN_UM = 2000  # hard stroke 2 mm inside the mechanical end stops
SOFT_ZONE_UM = 10000  # soft walls over the last 10 mm before the hard limits
ROD_SPEED_LIMIT_UM_S = 100000  # 100 mm/s; the default exercise peaks below 20 mm/s
# the actuator's own ceiling: 12000 rpm no-load (maxon RE 30) x 2 mm/rev = 400 mm/s
MAX_PHYSICAL_SPEED_UM_S = 400000
ROD_FORCE_LIMIT_DN = 5000  # 500 N per rod on the wearer (the drives trip at 0x2011, 800 N)
STALE_LIMIT_CYCLES = 3
# control cycles skipped in a row (a SYNC fell due before the last cycle's control ran):
# one is host jitter, two leave the drives 3 cycles on one torque; their own RPDO deadline
# (5 cycles) is the backstop when the controller stops altogether
OVERRUN_LIMIT = 2


class SupervisorConfig:
    """Limits of the supervisor; every value an integer in the unit its name says.

    Defaults: hard stroke 2 mm inside the 165..335 mm ends, soft walls over 10 mm before
    them, rod speed 100 mm/s, rod force 500 N, three stale TPDO1 in a row, the heartbeat
    consumer time of the drive set-up contract (2.5 producer periods)."""

    def __init__(
        self,
        torque_limit_permille,
        hard_min_inc=None,
        hard_max_inc=None,
        soft_zone_inc=None,
        rod_speed_limit_inc_s=None,
        max_physical_speed_inc_s=None,
        rod_force_limit_dN=ROD_FORCE_LIMIT_DN,
        stale_limit_cycles=STALE_LIMIT_CYCLES,
        heartbeat_timeout_us=None,
        overrun_limit=OVERRUN_LIMIT,
    ):
        if not 0 <= torque_limit_permille <= 32767:
            raise ValueError("torque_limit_permille must be 0..32767")
        if hard_min_inc is None:
            hard_min_inc = um_to_inc(HARD_MARGIN_UM)
        if hard_max_inc is None:
            hard_max_inc = um_to_inc(units.ROD_STROKE_UM - HARD_MARGIN_UM)
        if soft_zone_inc is None:
            soft_zone_inc = um_to_inc(SOFT_ZONE_UM)
        if rod_speed_limit_inc_s is None:
            rod_speed_limit_inc_s = um_to_inc(ROD_SPEED_LIMIT_UM_S)
        if max_physical_speed_inc_s is None:
            max_physical_speed_inc_s = um_to_inc(MAX_PHYSICAL_SPEED_UM_S)
        if heartbeat_timeout_us is None:
            heartbeat_timeout_us = contract.consumer_time_ms(contract.HEARTBEAT_PERIOD_MS) * 1000
        if not hard_min_inc < hard_max_inc or soft_zone_inc <= 0:
            raise ValueError("the hard stroke must be an interval and the soft zone positive")
        if 2 * soft_zone_inc > hard_max_inc - hard_min_inc:
            raise ValueError("the soft zones may not overlap")
        if not 0 < rod_speed_limit_inc_s < max_physical_speed_inc_s:
            raise ValueError("the speed limit must be positive and below the physical speed")
        if overrun_limit < 1:
            raise ValueError("overrun_limit must be at least 1")
        if rod_force_limit_dN <= 0 or stale_limit_cycles < 1 or heartbeat_timeout_us < 0:
            raise ValueError("force limit, stale cycles positive; heartbeat timeout >= 0")
        self.torque_limit_permille = torque_limit_permille
        self.hard_min_inc = hard_min_inc
        self.hard_max_inc = hard_max_inc
        self.soft_zone_inc = soft_zone_inc
        self.rod_speed_limit_inc_s = rod_speed_limit_inc_s
        self.max_physical_speed_inc_s = max_physical_speed_inc_s
        self.rod_force_limit_dN = rod_force_limit_dN
        self.stale_limit_cycles = stale_limit_cycles
        self.overrun_limit = overrun_limit
        self.heartbeat_timeout_us = heartbeat_timeout_us


class Supervisor:
    def __init__(self, config):
        self.config = config
        self.limited = [False] * N
        self.walled = [False] * N
        self.latches = 0  # stops latched since start (the controller sends one EMCY each)
        self.clear()

    def clear(self):
        """Forget the latched stop (operator reset)."""
        self.stop_code = STOP_NONE
        self.stop_rod = -1

    def latch(self, code, rod):
        """Latch a stop found outside the cycle checks (e.g. the boot); the first stays."""
        if self.stop_code == STOP_NONE:
            self.stop_code = code
            self.stop_rod = rod
            self.latches += 1

    def check(self, meas, overruns_in_row=0):
        """Checks of a running cycle; returns the latched stop code (STOP_NONE: go on).
        overruns_in_row: control cycles skipped just before this one."""
        if self.stop_code != STOP_NONE:
            return self.stop_code
        c = self.config
        if overruns_in_row >= c.overrun_limit:
            self.latch(STOP_OVERRUN, -1)
            return self.stop_code
        for rod in range(N):
            if meas.stale_cycles[rod] >= c.stale_limit_cycles:
                self.latch(STOP_LOST_FEEDBACK, rod)
                return self.stop_code
            age_us = meas.heartbeat_age_us[rod]  # -1: none heard; 0 timeout: no heartbeats
            if c.heartbeat_timeout_us and (age_us < 0 or age_us > c.heartbeat_timeout_us):
                self.latch(STOP_LOST_FEEDBACK, rod)
                return self.stop_code
        rod = _first_not_enabled(meas.state)
        if rod >= 0:
            self.latch(STOP_DRIVE_NOT_ENABLED, rod)
            return self.stop_code
        for rod in range(N):
            if meas.fresh[rod] and _above(meas.velocity_inc_s[rod], c.max_physical_speed_inc_s):
                self.latch(STOP_SENSOR_JUMP, rod)
                return self.stop_code
        for rod in range(N):
            pos = meas.position_inc[rod]
            if pos < c.hard_min_inc or pos > c.hard_max_inc:
                self.latch(STOP_OVER_STROKE, rod)
                return self.stop_code
        for rod in range(N):
            if _above(meas.velocity_inc_s[rod], c.rod_speed_limit_inc_s):
                self.latch(STOP_ROD_SPEED, rod)
                return self.stop_code
        for rod in range(N):
            if _above(meas.force_dN[rod], c.rod_force_limit_dN):
                self.latch(STOP_ROD_FORCE, rod)
                return self.stop_code
        return self.stop_code

    def check_enabling(self, meas):
        """Checks while the drives are enabled; returns the latched stop code."""
        if self.stop_code != STOP_NONE:
            return self.stop_code
        for rod in range(N):
            if meas.fresh[rod] and meas.state[rod] == cia402.FAULT:
                self.latch(STOP_DRIVE_FAULT, rod)
                break
        return self.stop_code

    def limit(self, torques, meas):
        """Bound the commanded torques in place: the torque limit, then the soft walls
        (positive torque lengthens a rod)."""
        c = self.config
        limit = c.torque_limit_permille
        zone = c.soft_zone_inc
        for rod in range(N):
            t = torques[rod]
            self.limited[rod] = t > limit or t < -limit
            t = clamp(t, -limit, limit)
            pos = meas.position_inc[rod]
            room = c.hard_max_inc - pos  # increments left before the outer limit
            walled = False
            if t > 0 and room < zone:
                t = t * room // zone if room > 0 else 0  # floor: never more than allowed
                walled = True
            room = pos - c.hard_min_inc
            if t < 0 and room < zone:
                t = -((-t) * room // zone) if room > 0 else 0
                walled = True
            self.walled[rod] = walled
            torques[rod] = t


def _above(value, limit):
    return value > limit or value < -limit


def _first_not_enabled(states):
    """The rod to blame: the first drive in FAULT (REACTION ACTIVE), else the first one not
    OPERATION ENABLED, else -1."""
    for rod in range(N):
        if states[rod] == cia402.FAULT or states[rod] == cia402.FAULT_REACTION_ACTIVE:
            return rod
    for rod in range(N):
        if states[rod] != cia402.OPERATION_ENABLED:
            return rod
    return -1
