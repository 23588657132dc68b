"""The supervisor: the checks before the controller acts and the limits after it.

It sits in two slots of the control pipeline (firmware/controller.py): `check(meas)` runs
after the measure phase and before any reference or tracker, and may stop the run;
`limit(torques, meas)` runs after the tracker and bounds every command that goes on the bus.
A stop latches: its code, rod and per-rod stop categories stay until the operator's reset
(`accept_reset`, only if `cause_persists` says the cause is gone). Latched stops (codes
below) and the non-latching limit flags of `limit` (`limited`, `walled`: a command was
shaped, nothing is wrong) are kept apart.

Checks of a running cycle, in this order (the first that fires is latched), each on the
measurements of this cycle, so each detects within one cycle of the TPDO1 (or TPDO2) that
shows it:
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
- sensor plausibility (firmware/plausibility.py, its docstring has the reasoning):
  STOP_TORQUE_IMPLAUSIBLE (torque actual off every recent command: runaway),
  STOP_FROZEN_ENCODER, STOP_STUCK_LOAD_CELL, STOP_LOAD_CELL_MISMATCH (load cell vs the
  motor torque's force). Sensor faults come before the limits below, which they would
  otherwise misreport.
- STOP_OVER_STROKE: a rod outside the hard stroke [hard_min_inc, hard_max_inc].
- STOP_ROD_SPEED: a rod's velocity estimate beyond `rod_speed_limit_inc_s`.
- STOP_ROD_FORCE: a rod's load cell beyond `rod_force_limit_dN` (either sign).
- STOP_FORCE_FIGHT: the posture's residual (firmware/posture_monitor.py: FK on
  load-cell-corrected lengths) beyond `fight_tolerance_um`: no rigid posture fits the four
  rods. On the independent plant rods that disagree show up here directly; on the coupled
  plant the straps turn a disagreement into force, which the correction gives back as a
  consistent length, so there the residual sees an encoder and a load cell that disagree
  (an offset, a force step) and the fight itself is bounded by the rod force limit.
  Default 6 mm: the healthy `rod-exercise` on the independent plant reaches 3.98 mm (its
  lateral moves are 3.2 mm off any rigid posture by design).
- STOP_RANGE_OF_MOTION: the posture beyond the range of motion, per axis and combined
  (sum((angle/limit)^2) > 1, see firmware/posture_monitor.py for why this figure). Defaults:
  the lumbar norms, axial rotation 30 each side, flexion 60, extension 25, lateral flexion
  25 each side (ROM_LIMITS_DEG); PAPER_ROM_LIMITS_DEG allows the paper's motion (73).
While the drives are enabled (`check_enabling`):
- STOP_DRIVE_FAULT: a fresh statusword shows a drive in FAULT: it faulted, or it refused
  the fault reset of an operator reset because the cause persists. The controller goes
  back to STOPPED, so the operator can reset again once the cause is gone (a refused reset
  is used up, never retried by itself).
Limits (`limit`), never latching:
- the commanded torque to +-torque_limit_permille, whatever the tracker asked for;
- soft stroke walls: within `soft_zone_inc` of a hard stroke limit, torque that drives the
  rod further out is scaled down linearly, to zero at the limit; torque back inwards is free.

Reactions: IEC 60204-1 stop categories, per hazard and per rod (STOP_CATEGORY), carried
out through the CiA 402 state machine with controlwords only (CATEGORY_CONTROLWORD):
0 = disable voltage (power stage off at once), 1 = quick stop (the drive brakes along
0x6085 and, with the set-up's 0x605A = 6, holds in QUICK STOP ACTIVE) until the rod is
seen at rest (`stop_controlword`), then disable voltage: the torque goes off on the
controller's word once the rod has stopped, and a drive whose controller is lost keeps
holding instead of dropping the trunk; 2 = halt, controlword bit 8 (the drive stays OPERATION
ENABLED, brakes along 0x6085 and holds; hostsim/drive/node.py `_drive_power_stage` does so,
holding with its speed loop at zero, and a system test checks it). The device holds a
person's trunk: torque off lets the trunk sag onto the wearer (who carries only part of it),
so category 0 is used only on a drive whose torque or speed can no longer be trusted,
while the others hold:
- category 2 for every rod on motion-limit hazards where the drives are healthy and the
  danger is going further: over-stroke, rod speed, range of motion (holding keeps the
  trunk where it is; letting go would let gravity carry a flexed trunk further);
- category 1 for every rod where holding would keep the danger applied or the controller's
  view is incomplete: rod force (ramp the force off the wearer), force fight (the held
  rods would keep fighting), load cell stuck or off the torque (a force nobody can see
  should not be held indefinitely), lost feedback, overrun, a drive fault or a drive out
  of OPERATION ENABLED (the drives' own reactions then take over, DESIGN.md's default);
- category 0 on the faulty rod and 2 on the others for a runaway (torque actual off the
  command: braking through a wrong-signed torque loop would accelerate), a frozen encoder
  and a position jump (a drive brakes on its own speed from that encoder: nothing to brake
  on). The three other rods hold the trunk (three rods determine its three angles).

Every stop is monitored (`stop_controlword`): a rod that, in its quick stop or halt, gets
faster than it was at the stop by more than `stop_overspeed_inc_s` (50 mm/s) is not being
stopped: the drive brakes through a loop that drives it (a runaway the checks above found
first as something else, e.g. a force fight). Its torque goes off (category 0, for the rest
of the stop) and the other rods keep their category.

Reset: the operator's reset in STOPPED is refused (the controller counts it in
`refused_resets` and says so in the stop text) while `cause_persists`: lost feedback
(stale TPDO1 or heartbeat), rod speed or force beyond its limit, the posture's residual
beyond the fight tolerance (after a force fight), a load cell still repeating its reading
(the monitors keep running while stopped, `observe`). After a position jump every reset is
refused: the encoder may be left offset, and an offset shows in the posture's residual at
only about a quarter of its size, so nothing seen at rest can clear it; the way back is to
re-home the drive (restart the system, whose boot homes the drives). Causes seen only in motion
(frozen encoder, torque, load cell vs torque) or events (overrun, a drive's fault, which the
drive's own
fault reset refuses while it persists) cannot be re-evaluated at rest: the reset is taken
and the check finds them again within its detection time once the rods move. The way back
from beyond a limit: a rod stopped beyond its hard stroke, or a posture beyond the range of
motion, would otherwise never be reset; `accept_reset` records how far beyond it is
(`stroke_allowance_inc`, `rom_allowance_q30`) and the check then only stops if it goes
further out, the allowance shrinking as it comes back (a ratchet), while the soft walls
already refuse outward torque beyond the hard stroke.

Stop codes are small integers (cheap to store and send); `STOP_TEXT` is the table of their
descriptions and `STOP_EMCY` their EMCY codes (protocol/emcy.py: 0xFF0x from the
controller's supervisor); the controller composes the operator's text from code, rod and
details. Units: positions pos_inc, velocities inc/s, force dN (0.1 N), torque in per
mille of rated torque, time us, angles urad, lengths um.
"""

from firmware import plausibility
from firmware.cycle import um_to_inc_rate as um_to_inc
from firmware.geometry import DEFAULT_GEOMETRY
from firmware.int32 import clamp
from firmware.posture_monitor import PostureMonitor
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
STOP_RANGE_OF_MOTION = 10
STOP_FORCE_FIGHT = 11
STOP_FROZEN_ENCODER = 12
STOP_STUCK_LOAD_CELL = 13
STOP_TORQUE_IMPLAUSIBLE = 14
STOP_LOAD_CELL_MISMATCH = 15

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
    STOP_RANGE_OF_MOTION: "posture beyond the range of motion",
    STOP_FORCE_FIGHT: "rod lengths fit no rigid posture (rods fight or a sensor lies)",
    STOP_FROZEN_ENCODER: "encoder frozen while the drive reports motion",
    STOP_STUCK_LOAD_CELL: "load cell stuck (identical readings)",
    STOP_TORQUE_IMPLAUSIBLE: "torque actual differs from the command (runaway)",
    STOP_LOAD_CELL_MISMATCH: "load cell disagrees with the motor torque",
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
    STOP_RANGE_OF_MOTION: emcy.SUP_RANGE_OF_MOTION,
    STOP_FORCE_FIGHT: emcy.SUP_FORCE_FIGHT,
    STOP_FROZEN_ENCODER: emcy.SUP_FROZEN_ENCODER,
    STOP_STUCK_LOAD_CELL: emcy.SUP_STUCK_LOAD_CELL,
    STOP_TORQUE_IMPLAUSIBLE: emcy.SUP_TORQUE_IMPLAUSIBLE,
    STOP_LOAD_CELL_MISMATCH: emcy.SUP_LOAD_CELL_MISMATCH,
}

# IEC 60204-1 stop categories as CiA 402 controlwords (the module docstring says why)
CAT_TORQUE_OFF = 0  # disable voltage: the power stage off at once
CAT_CONTROLLED_OFF = 1  # quick stop: brake along 0x6085, then disabled (0x605A set-up)
CAT_HOLD = 2  # halt (bit 8): brake along 0x6085, stay OPERATION ENABLED and hold
CATEGORY_CONTROLWORD = (
    cia402.CONTROLWORD_DISABLE_VOLTAGE,
    cia402.CONTROLWORD_QUICK_STOP,
    cia402.CONTROLWORD_ENABLE_OPERATION | cia402.CW_HALT,
)
# stop code -> (category of the rod to blame, category of the others)
STOP_CATEGORY = {
    STOP_DRIVE_NOT_ENABLED: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_SDO_SETUP_FAILED: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_DRIVE_FAULT: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_LOST_FEEDBACK: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_SENSOR_JUMP: (CAT_TORQUE_OFF, CAT_HOLD),
    STOP_OVER_STROKE: (CAT_HOLD, CAT_HOLD),
    STOP_ROD_SPEED: (CAT_HOLD, CAT_HOLD),
    STOP_ROD_FORCE: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_OVERRUN: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_RANGE_OF_MOTION: (CAT_HOLD, CAT_HOLD),
    STOP_FORCE_FIGHT: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_FROZEN_ENCODER: (CAT_TORQUE_OFF, CAT_HOLD),
    STOP_STUCK_LOAD_CELL: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
    STOP_TORQUE_IMPLAUSIBLE: (CAT_TORQUE_OFF, CAT_HOLD),
    STOP_LOAD_CELL_MISMATCH: (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF),
}
_PLAUSIBILITY_STOP = (
    STOP_NONE,
    STOP_STUCK_LOAD_CELL,
    STOP_FROZEN_ENCODER,
    STOP_TORQUE_IMPLAUSIBLE,
    STOP_LOAD_CELL_MISMATCH,
)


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
URAD_PER_DEG_NUM = 17453293  # pi / 180 rad in urad, x 1000
# range of motion (lumbar norms, Magee; AMA; DESIGN.md section 6), degrees: axial rotation
# each side, flexion, extension, lateral flexion each side
ROM_LIMITS_DEG = (30, 60, 25, 25)
# the paper's motion (73) asks for 100 deg flexion and 40 deg lateral flexion: a
# configuration that allows it (the default geometry's stroke does not: GEOMETRY.md)
PAPER_ROM_LIMITS_DEG = (30, 105, 25, 45)
STRAP_N_M = 20000  # strap/rod compliance, 20 kN/m (DESIGN.md section 6)
FK_ITERATIONS = 1
FIGHT_TOLERANCE_UM = 6000
STUCK_CYCLES = 25  # 50 ms of identical load cell readings
FROZEN_CYCLES = 3  # 3 identical positions in a row (6 ms) ...
FROZEN_SPEED_UM_S = 2000  # ... while the drive reports 2 mm/s or more
TORQUE_TOLERANCE_PERMILLE = 100
TORQUE_FLOOR_PERMILLE = 10  # below it a reversed torque cannot be told from rounding
TORQUE_SAMPLES = 1
LOAD_CELL_TOLERANCE_DN = 1500
LOAD_CELL_SAMPLES = 2
# category 1: a rod counts as stopped after 5 fresh samples (10 ms) at or below 1 mm/s
REST_SPEED_UM_S = 1000
REST_CYCLES = 5
# a stopping rod that gets 50 mm/s faster than it was at the stop is not stopping: torque off
STOP_OVERSPEED_UM_S = 50000


def deg_to_urad(deg):
    return (deg * URAD_PER_DEG_NUM + 500) // 1000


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
        rom_limits_urad=None,
        strap_N_m=STRAP_N_M,
        fk_iterations=FK_ITERATIONS,
        fight_tolerance_um=FIGHT_TOLERANCE_UM,
        stuck_cycles=STUCK_CYCLES,
        frozen_cycles=FROZEN_CYCLES,
        frozen_speed_inc_s=None,
        torque_tolerance_permille=TORQUE_TOLERANCE_PERMILLE,
        torque_floor_permille=TORQUE_FLOOR_PERMILLE,
        torque_samples=TORQUE_SAMPLES,
        load_cell_tolerance_dN=LOAD_CELL_TOLERANCE_DN,
        load_cell_samples=LOAD_CELL_SAMPLES,
        geometry=DEFAULT_GEOMETRY,
        rest_speed_inc_s=None,
        rest_cycles=REST_CYCLES,
        stop_overspeed_inc_s=None,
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
        if rest_speed_inc_s is None:
            rest_speed_inc_s = um_to_inc(REST_SPEED_UM_S)
        if rest_speed_inc_s <= 0 or rest_cycles < 1:
            raise ValueError("rest speed and rest cycles must be positive")
        self.rest_speed_inc_s = rest_speed_inc_s
        self.rest_cycles = rest_cycles
        if stop_overspeed_inc_s is None:
            stop_overspeed_inc_s = um_to_inc(STOP_OVERSPEED_UM_S)
        if stop_overspeed_inc_s <= 0:
            raise ValueError("stop_overspeed_inc_s must be positive")
        self.stop_overspeed_inc_s = stop_overspeed_inc_s
        if rom_limits_urad is None:
            rom_limits_urad = tuple(deg_to_urad(d) for d in ROM_LIMITS_DEG)
        if frozen_speed_inc_s is None:
            frozen_speed_inc_s = um_to_inc(FROZEN_SPEED_UM_S)
        if len(rom_limits_urad) != 3 + 1 or min(rom_limits_urad) <= 0:
            raise ValueError("rom_limits_urad: (axial, flexion, extension, lateral), all > 0")
        if strap_N_m <= 0 or fk_iterations < 1 or fight_tolerance_um <= 0:
            raise ValueError("strap stiffness, FK iterations and fight tolerance must be > 0")
        if min(stuck_cycles, frozen_cycles, frozen_speed_inc_s, torque_samples) < 1:
            raise ValueError("plausibility cycles, samples and speeds must be positive")
        if min(torque_tolerance_permille, load_cell_tolerance_dN, load_cell_samples) < 1:
            raise ValueError("plausibility tolerances must be positive")
        if not 0 <= torque_floor_permille <= torque_tolerance_permille:
            raise ValueError("torque_floor_permille must be 0..torque_tolerance_permille")
        self.rom_limits_urad = tuple(rom_limits_urad)
        self.strap_N_m = strap_N_m
        self.fk_iterations = fk_iterations
        self.fight_tolerance_um = fight_tolerance_um
        self.stuck_cycles = stuck_cycles
        self.frozen_cycles = frozen_cycles
        self.frozen_speed_inc_s = frozen_speed_inc_s
        self.torque_tolerance_permille = torque_tolerance_permille
        self.torque_floor_permille = torque_floor_permille
        self.torque_samples = torque_samples
        self.load_cell_tolerance_dN = load_cell_tolerance_dN
        self.load_cell_samples = load_cell_samples
        self.geometry = geometry


class Supervisor:
    def __init__(self, config):
        self.config = config
        self.limited = [False] * N
        self.walled = [False] * N
        self.latches = 0  # stops latched since start (the controller sends one EMCY each)
        self.escalations = 0  # rods whose stop monitoring switched their torque off
        self.posture = PostureMonitor(
            config.geometry, config.rom_limits_urad, config.strap_N_m, config.fk_iterations
        )
        self.plausibility = plausibility.Plausibility(config)
        self.categories = [CAT_CONTROLLED_OFF] * N  # of the latched stop, per rod
        # the way back after a stop beyond a limit (see the module docstring): how far
        # beyond its hard stroke each rod may still be, and the range-of-motion figure
        # allowed, both shrinking as the rods come back; 0 once inside
        self.stroke_allowance_inc = [0] * N
        self.rom_allowance_q30 = 0
        self.clear()

    def clear(self):
        """Forget the latched stop (operator reset)."""
        self.stop_code = STOP_NONE
        self.stop_rod = -1
        self.rest_count = [0] * N  # category 1: fresh samples at rest in a row, per rod
        self.released = [False] * N  # category 1: at rest, torque off (disable voltage)
        self.stop_speed = [-1] * N  # |velocity| at the first fresh sample of the stop, inc/s

    def restart(self):
        """A run starts or resumes: the monitors start from what they see next."""
        self.posture.reset()
        self.plausibility.restart()

    def latch(self, code, rod):
        """Latch a stop found outside the cycle checks (e.g. the boot); the first stays."""
        if self.stop_code == STOP_NONE:
            self.stop_code = code
            self.stop_rod = rod
            self.latches += 1
            blamed, others = STOP_CATEGORY.get(code, (CAT_CONTROLLED_OFF, CAT_CONTROLLED_OFF))
            for r in range(N):
                self.categories[r] = blamed if r == rod else others

    def stop_controlword(self, rod, meas=None):
        """The controlword that carries out the latched stop's category on this rod.

        Category 1 is a quick stop until the rod is seen at rest (fresh samples with
        |velocity| <= rest_speed_inc_s for rest_cycles in a row), then disable voltage: the
        drives' quick stop holds (0x605A = 6, protocol/contract.py), so that a drive left
        alone (the controller lost) holds the trunk; the torque goes off only on the
        controller's word, once the rod has stopped. Without meas (no evidence of rest) the
        quick stop stays."""
        category = self.categories[rod]
        if meas is not None and category != CAT_TORQUE_OFF and meas.fresh[rod]:
            # the stop is monitored: a rod that gets faster than it was at the stop by more
            # than stop_overspeed_inc_s is not being stopped (a runaway brakes through its own
            # wrong-signed loop): torque off, category 0, for the rest of the stop
            speed = meas.velocity_inc_s[rod]
            speed = -speed if speed < 0 else speed
            if self.stop_speed[rod] < 0:
                self.stop_speed[rod] = speed
            elif speed > self.stop_speed[rod] + self.config.stop_overspeed_inc_s:
                self.categories[rod] = CAT_TORQUE_OFF
                self.escalations += 1
                return CATEGORY_CONTROLWORD[CAT_TORQUE_OFF]
        if category != CAT_CONTROLLED_OFF:
            return CATEGORY_CONTROLWORD[category]
        if meas is not None and not self.released[rod]:
            c = self.config
            if meas.fresh[rod] and not _above(meas.velocity_inc_s[rod], c.rest_speed_inc_s):
                self.rest_count[rod] += 1
                if self.rest_count[rod] >= c.rest_cycles:
                    self.released[rod] = True
            elif meas.fresh[rod]:
                self.rest_count[rod] = 0
        if self.released[rod]:
            return cia402.CONTROLWORD_DISABLE_VOLTAGE
        return cia402.CONTROLWORD_QUICK_STOP

    def observe(self, meas):
        """Keep the monitors' evidence current while stopped (a reset re-evaluates it)."""
        self.posture.update(meas)
        self.plausibility.update(meas)

    def check(self, meas, overruns_in_row=0):
        """Checks of a running cycle; returns the latched stop code (STOP_NONE: go on).
        overruns_in_row: control cycles skipped just before this one."""
        if self.stop_code != STOP_NONE:
            return self.stop_code
        c = self.config
        # the monitors see every cycle, whatever fires first
        kind = self.plausibility.update(meas)
        self.posture.update(meas)
        if overruns_in_row >= c.overrun_limit:
            self.latch(STOP_OVERRUN, -1)
            return self.stop_code
        rod = self._lost_feedback(meas)
        if rod >= 0:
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
        if kind != plausibility.NONE:
            self.latch(_PLAUSIBILITY_STOP[kind], self.plausibility.rod)
            return self.stop_code
        rod = self._over_stroke(meas)
        if rod >= 0:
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
        if self.posture.residual_um > c.fight_tolerance_um:
            self.latch(STOP_FORCE_FIGHT, -1)
            return self.stop_code
        if self._beyond_rom():
            self.latch(STOP_RANGE_OF_MOTION, -1)
        return self.stop_code

    def _lost_feedback(self, meas):
        c = self.config
        for rod in range(N):
            if meas.stale_cycles[rod] >= c.stale_limit_cycles:
                return rod
            age_us = meas.heartbeat_age_us[rod]  # -1: none heard; 0 timeout: no heartbeats
            if c.heartbeat_timeout_us and (age_us < 0 or age_us > c.heartbeat_timeout_us):
                return rod
        return -1

    def _over_stroke(self, meas):
        """The first rod beyond its hard stroke (and beyond its allowance), else -1; the
        allowances shrink to what is left of each excursion."""
        c = self.config
        found = -1
        for rod in range(N):
            pos = meas.position_inc[rod]
            excess = c.hard_min_inc - pos if pos < c.hard_min_inc else pos - c.hard_max_inc
            if excess < 0:
                excess = 0
            allowance = self.stroke_allowance_inc[rod]
            if excess > allowance and found < 0:
                found = rod
            elif excess < allowance:
                self.stroke_allowance_inc[rod] = excess
        return found

    def _beyond_rom(self):
        rom = self.posture.rom_q30
        allowance = self.rom_allowance_q30
        if rom > ROM_ONE_Q30 and rom > allowance:
            return True
        if rom < allowance:
            self.rom_allowance_q30 = rom if rom > ROM_ONE_Q30 else 0
        return False

    def cause_persists(self, meas):
        """On an operator reset: is the latched stop's cause still there in this cycle's
        measurements? (The module docstring lists what each stop re-evaluates.)"""
        code = self.stop_code
        c = self.config
        rod = self.stop_rod
        if code == STOP_LOST_FEEDBACK:
            return self._lost_feedback(meas) >= 0
        if code == STOP_ROD_SPEED:
            for r in range(N):
                if _above(meas.velocity_inc_s[r], c.rod_speed_limit_inc_s):
                    return True
            return False
        if code == STOP_ROD_FORCE:
            for r in range(N):
                if _above(meas.force_dN[r], c.rod_force_limit_dN):
                    return True
            return False
        if code == STOP_SENSOR_JUMP:
            # an encoder that jumped may be left offset: one rod's offset shows in the
            # posture's residual at about a quarter of its size (16 mm left 4.2 mm, inside
            # the fight tolerance), so no check at rest can clear it: the position is not
            # trusted again until the drive is re-homed (a new boot of the system)
            return True
        if code == STOP_FORCE_FIGHT:
            return self.posture.residual_um > c.fight_tolerance_um
        if code == STOP_STUCK_LOAD_CELL:
            return self.plausibility.same_force[rod] >= c.stuck_cycles
        return False

    def accept_reset(self, meas):
        """A reset is accepted: rods left beyond their hard stroke, and a posture left beyond
        the range of motion, may resume from there but only come back (the allowances)."""
        c = self.config
        for rod in range(N):
            pos = meas.position_inc[rod]
            excess = c.hard_min_inc - pos if pos < c.hard_min_inc else pos - c.hard_max_inc
            self.stroke_allowance_inc[rod] = excess if excess > 0 else 0
        rom = self.posture.rom_q30
        self.rom_allowance_q30 = rom if rom > ROM_ONE_Q30 else 0
        self.clear()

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
        self.plausibility.record_commands(torques)


ROM_ONE_Q30 = 1 << 30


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
