"""The controller node: one fixed-rate control cycle over CANopen, integers only.

Phases: BOOT (wait for every drive's boot-up) -> CONFIGURE (SDO set-up of each drive, then
NMT start) -> ENABLE (SYNC running, CiA 402 enable sequence) -> RUN (trajectory and
control) -> STOPPED (latched when the supervisor stops the run: each drive gets the
controlword of its stop category, firmware/supervisor.py, torque 0). Only an explicit
`request_reset()` while STOPPED leaves it (a reset asked for in any other phase is
ignored), and only once the supervisor finds the stop's cause gone (else it is refused and
counted): one cycle of fault reset (RESET), then ENABLE again, and the trajectory restarts
from where the rods are. A failed configuration ends in FAILED: no NMT start, no SYNC,
until an operator reset, which sends NMT reset node to every drive and boots again from
BOOT. A drive that drops out while ENABLE or RUN (a boot-up, or an NMT state other than
OPERATIONAL: firmware/canopen_master.py) is a lost drive: the stop path
(STOP_LOST_FEEDBACK); since it has lost its set-up, the operator's reset then boots every
drive again too.

One cycle, in this order every time (DESIGN.md section 3):
  t_k                SYNC goes out (on the grid t_0 + k x cycle_us, t_0 fixed at NMT start)
  TPDO1s arrive      feedback is recorded as it comes
  all four in, or t_k + deadline_us with whatever came (stale rods are counted)
                     -> the pipeline -> RPDO1s
  t_k+1              the drives apply the RPDO1s at the next SYNC
A late step never bursts: a SYNC slot that passed entirely, or by more than
sync_late_limit_us, is skipped and counted as an overrun, never replayed, and the next
SYNC is the next slot of the grid; a SYNC that falls due while the previous cycle's
pipeline has not run drops that control (an overrun too), it is not run late. The
controller's heartbeat keeps its own grid the same way (one heartbeat after a stall).

Time: the host passes now_us; the firmware keeps only stamps of its wrapping 32-bit
microsecond timer (firmware/timebase.py) and compares them through ticks_diff, so SYNC,
heartbeats, deadlines and SDO timeouts run on across the timer's wrap (2^32 us) and the
int32 one (2^31 us). next_step_us() turns a stamp back into host time relative to the
last now_us seen (the node interface speaks host time).

The pipeline (`_control`), in a fixed order:
  measure     all four rods from the CANopen master: position, velocity estimate, rod
              force, freshness, drive state (firmware/cycle.py)
  phase       enable / reset sequence with the supervisor's enabling checks; in RUN its
              run checks (firmware/supervisor.py)
  reference   the reference source at the SYNC instant, in encoder units
  tracker     four rods at once (firmware/rod_control.py ParallelPd, or any tracker with
              the same interface), so coupling laws fit: firmware/synchronisation.py
              wraps a tracker with a synchronisation strategy
  limit       the supervisor bounds every torque
  pack        RPDO1 (controlword, target torque) per drive

Configuration is split from state: ControllerConfig holds descriptions (the tracker's and
the reference's configuration objects have `new()`), the node builds the stateful parts.
Units: time in integer microseconds (the step never reads a clock), rod positions in
encoder increments inside the loop and micrometres at the reference, torque in per mille
of rated torque.
"""

from firmware.canopen_master import CanopenMaster
from firmware.cycle import RodMeasurements, RodReferences
from firmware.supervisor import (
    STOP_DRIVE_FAULT,
    STOP_DRIVE_NOT_ENABLED,
    STOP_EMCY,
    STOP_FORCE_FIGHT,
    STOP_FROZEN_ENCODER,
    STOP_LOAD_CELL_MISMATCH,
    STOP_LOST_FEEDBACK,
    STOP_NONE,
    STOP_OVERRUN,
    STOP_RANGE_OF_MOTION,
    STOP_SDO_SETUP_FAILED,
    STOP_TEXT,
    STOP_TORQUE_IMPLAUSIBLE,
    Supervisor,
    SupervisorConfig,
)
from firmware.timebase import ticks_add, ticks_diff, ticks_us
from protocol import cia402, contract, emcy, ids, nmt, pdo, units

PHASE_BOOT = 0
PHASE_ENABLE = 1
PHASE_RUN = 2
PHASE_STOPPED = 3
PHASE_CONFIGURE = 4
PHASE_RESET = 5
PHASE_FAILED = 6
PHASE_NAMES = ("BOOT", "ENABLE", "RUN", "STOPPED", "CONFIGURE", "RESET", "FAILED")

N = ids.N_RODS
MIN_CYCLE_US = 200  # the drives' RPDO deadline (5 cycles) is set in whole ms: at least 1
MAX_CYCLE_US = 1000000
# 0x1017 is 16 bits, and so is the consumer time (2.5 periods) in 0x1016
MAX_HEARTBEAT_MS = 0xFFFF * contract.CONSUMER_SLACK_DEN // contract.CONSUMER_SLACK_NUM


class ControllerConfig:
    """tracker: a tracker configuration with `new()` and `torque_limit_permille` (e.g.
    firmware.rod_control.RodPdConfig); reference: a reference description with `new()`;
    supervisor: a SupervisorConfig (default: the tracker's torque limit and the heartbeat
    consumer time of `heartbeat_period_ms`).

    cycle_us: 200 us .. 1 s (the drives' RPDO deadline, 5 cycles, is set in whole ms);
    deadline_us: inside the cycle; heartbeat_period_ms: the controller's and the drives'
    heartbeat producer time, 1..26214 ms (its 2.5-fold consumer time fits 16 bits), or 0:
    no heartbeat produced or watched (CiA 301); sync_late_limit_us: a SYNC slot is still
    served when the step comes at most this late (default a third of the deadline, so the
    TPDO1s keep two thirds of it), else it is skipped; node_id 1..127, not a drive's."""

    def __init__(
        self,
        tracker,
        reference,
        cycle_us=units.DEFAULT_CYCLE_US,
        deadline_us=contract.TPDO1_DEADLINE_US,
        heartbeat_period_ms=None,
        node_id=ids.CONTROLLER_NODE_ID,
        sdo_setup=None,
        sync_counter_overflow=contract.SYNC_COUNTER_OVERFLOW,
        supervisor=None,
        sync_late_limit_us=None,
    ):
        if heartbeat_period_ms is None:
            heartbeat_period_ms = contract.HEARTBEAT_PERIOD_MS
        if sync_late_limit_us is None:
            sync_late_limit_us = deadline_us // 3
        _check_int("cycle_us", cycle_us, MIN_CYCLE_US, MAX_CYCLE_US)
        _check_int("deadline_us", deadline_us, 1, cycle_us - 1)
        _check_int("heartbeat_period_ms", heartbeat_period_ms, 0, MAX_HEARTBEAT_MS)
        _check_int("node_id", node_id, 1, 127)
        if ids.drive_index(node_id) >= 0:
            raise ValueError("node_id %d is a drive's" % node_id)
        _check_int("sync_late_limit_us", sync_late_limit_us, 0, deadline_us - 1)
        if sync_counter_overflow == 1 or not 0 <= sync_counter_overflow <= 240:
            raise ValueError("sync_counter_overflow must be 0 (no counter) or 2..240")
        self.tracker = tracker
        consumer_us = contract.consumer_time_ms(heartbeat_period_ms) * 1000
        if supervisor is None:
            supervisor = SupervisorConfig(
                tracker.torque_limit_permille, heartbeat_timeout_us=consumer_us
            )
        elif heartbeat_period_ms == 0 and supervisor.heartbeat_timeout_us:
            raise ValueError(
                "heartbeat_period_ms=0 produces no heartbeats: the supervisor's "
                "heartbeat_timeout_us must be 0"
            )
        self.supervisor = supervisor
        self.reference = reference  # a reference description with new() -> stateful source
        self.cycle_us = cycle_us
        self.deadline_us = deadline_us
        self.heartbeat_period_ms = heartbeat_period_ms
        self.sync_late_limit_us = sync_late_limit_us
        self.node_id = node_id
        self.sync_counter_overflow = sync_counter_overflow
        if sdo_setup is None:
            sdo_setup = contract.sdo_setup(
                node_id,
                heartbeat_period_ms,
                cycle_us,
                supervisor.torque_limit_permille,
                sync_counter_overflow=sync_counter_overflow,
            )
        self.sdo_setup = sdo_setup


def _check_int(name, value, lo, hi):
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise ValueError("%s must be an integer in %d..%d, not %r" % (name, lo, hi, value))


class ControllerNode:
    def __init__(self, config):
        self.config = config
        self.name = "controller"
        self.node_id = config.node_id
        self.master = CanopenMaster(config.node_id, config.sdo_setup, config.sync_counter_overflow)
        self.meas = RodMeasurements()
        self.refs = RodReferences()
        self.tracker = config.tracker.new()
        self.supervisor = Supervisor(config.supervisor)
        self.reference = config.reference.new()
        self.phase = PHASE_BOOT
        # time: stamps of the wrapping 32-bit timebase (firmware/timebase.py); SYNC slots
        # lie on the grid sync_origin_us + k x cycle_us, fixed at the NMT start
        self.heartbeat_period_us = config.heartbeat_period_ms * 1000  # 0: no heartbeat
        self.next_sync_us = 0
        self.cycle_start_us = 0
        self.control_pending = False
        self.heartbeat_due_us = 0
        self._now_us = 0  # the stamp of the last step or reception
        self._host_now_us = 0  # the host's time then (the node interface speaks host time)
        self._restart_pending = False  # NMT reset node to send at the next step
        self._due_us = None  # next_step_us(), host time
        self._due_stale = False
        # the last completed cycle and the counters, for telemetry()
        self.cycles_run = 0
        self.stale_rods = 0
        self.overruns = 0  # SYNC slots whose control did not run (skipped or left pending)
        self.overruns_in_row = 0  # skipped cycles since the last control ran
        self.ref_um = self.refs.ref_um  # the same list as reference_rods_um()
        self.torque_permille = [0] * N
        self.controlwords = [0] * N
        self.stop_reason = ""
        self.sdo_failure = None  # (node, index, subindex, abort code) of a failed set-up
        self.rejected_frames = 0
        self.reset_requested = False
        self.resets = 0
        self.restarts = 0  # boots again after an operator reset in FAILED
        self.refused_resets = 0  # operator resets refused while the stop's cause persisted
        self.observer = None  # callable(node) after every completed cycle (host probes)
        self._emcy_out = -1  # EMCY code to send with this cycle's RPDOs, -1: none

    # -- node interface ----------------------------------------------------------------
    def _clock(self, now_us):
        """The timer's stamp at host time now_us; remembers both for next_step_us()."""
        self._host_now_us = now_us
        now = ticks_us(now_us)
        self._now_us = now
        return now

    def _host_time(self, stamp_us):
        """Host time of a stamp near the last one seen (within 35.8 min)."""
        return self._host_now_us + ticks_diff(stamp_us, self._now_us)

    def receive(self, frame, now_us):
        """Record a delivered frame; True: step(now_us) may have work (e.g. all TPDO1 in)."""
        try:
            self.master.on_frame(frame, self._clock(now_us))
        except Exception:  # never let a frame take the controller down
            self.rejected_frames += 1
        return True

    def request_reset(self):
        """Operator's explicit reset after a stop (the only way out of STOPPED); ignored
        in any other phase, so that a reset pressed early cannot clear a later stop.
        In FAILED, or after a drive dropped out, it boots the drives again instead."""
        if self._restart_wanted():
            self._restart_configuration()
            return
        if self.phase == PHASE_STOPPED:
            self.reset_requested = True

    def next_step_us(self):
        if self._restart_pending:
            return self._host_now_us
        if self._due_stale:
            self._due_us = self._next_due_us()
            self._due_stale = False
        return self._due_us

    def _next_due_us(self):
        """Host time of the next timer work (at most once per step: only a step moves it)."""
        if self.phase == PHASE_BOOT or self.phase == PHASE_FAILED:
            return None
        if self.phase == PHASE_CONFIGURE:
            due = self.master.sdo_deadline_us()
            return None if due is None else self._host_time(due)
        now = self._now_us
        t = ticks_diff(self.next_sync_us, now)  # each due time as us from now
        if self.control_pending:
            d = ticks_diff(self.cycle_start_us, now) + self.config.deadline_us
            if d < t:
                t = d
        if self.heartbeat_period_us:
            d = ticks_diff(self.heartbeat_due_us, now)
            if d < t:
                t = d
        return self._host_now_us + t

    def step(self, now_us):
        out = self._step(self._clock(now_us))
        self._due_stale = True  # only a step moves the timers
        return out

    def _step(self, now):
        out = []
        if self._restart_pending:
            self._restart_pending = False
            out.append(self.master.reset_frame())
            return out
        if self.phase == PHASE_BOOT:
            if not self.master.all_booted():
                return out
            self.phase = PHASE_CONFIGURE
        if self.phase == PHASE_CONFIGURE:
            out.extend(self.master.configure(now))
            if self.master.config_error is not None:
                self._fail_configuration()
            elif self.master.configured():
                out.append(self.master.start_frame())
                self.phase = PHASE_ENABLE
                self.next_sync_us = ticks_add(now, self.config.cycle_us)
                if self.heartbeat_period_us:
                    out.append(nmt.heartbeat_frame(self.node_id, nmt.STATE_OPERATIONAL))
                    self.heartbeat_due_us = ticks_add(now, self.heartbeat_period_us)
            return out
        if self.phase == PHASE_FAILED:
            return out
        if self.phase == PHASE_ENABLE or self.phase == PHASE_RUN:
            self._watch_drives()
        late_us = ticks_diff(now, self.next_sync_us)
        if late_us >= 0:
            self._sync_slot(late_us, out)
        if self.control_pending and (
            self.master.all_tpdo1_in()
            or ticks_diff(now, self.cycle_start_us) >= self.config.deadline_us
        ):
            self.control_pending = False
            out.extend(self._control())
        period_us = self.heartbeat_period_us
        if period_us:
            late_us = ticks_diff(now, self.heartbeat_due_us)
            if late_us >= 0:
                out.append(nmt.heartbeat_frame(self.node_id, nmt.STATE_OPERATIONAL))
                # the next one on its own grid, never a burst of missed ones
                self.heartbeat_due_us = ticks_add(
                    self.heartbeat_due_us, (late_us // period_us + 1) * period_us
                )
        return out

    def _sync_slot(self, late_us, out):
        """A SYNC slot is due (late_us after it): serve it, or skip what is too late.

        Slots that passed entirely, and a slot more than sync_late_limit_us behind, are
        skipped and counted as overruns, never replayed; a pending control of the last
        cycle is dropped and counted too. A served SYNC keeps its slot's instant as the
        cycle's time, so the grid never drifts."""
        cycle_us = self.config.cycle_us
        skipped = late_us // cycle_us
        slot_us = ticks_add(self.next_sync_us, skipped * cycle_us)
        late_us -= skipped * cycle_us
        if self.control_pending:
            self.control_pending = False
            skipped += 1
        if late_us > self.config.sync_late_limit_us:
            skipped += 1
            self.next_sync_us = ticks_add(slot_us, cycle_us)
        else:
            out.append(self.master.sync_frame())
            self.cycle_start_us = slot_us
            self.next_sync_us = ticks_add(slot_us, cycle_us)
            self.control_pending = True
        self.overruns += skipped
        self.overruns_in_row += skipped

    def _watch_drives(self):
        """A drive that dropped out (boot-up, or NMT state no longer OPERATIONAL) while
        enabling or running is a lost drive: the stop path."""
        rod = self.master.lost_drive()
        if rod < 0:
            return
        link = self.master.drives[rod]
        self.supervisor.latch(STOP_LOST_FEEDBACK, rod)
        self._stop()
        if link.dropped:
            why = "sent a boot-up (it was reset or lost power)"
        else:
            why = "left NMT OPERATIONAL (heartbeat state 0x%02X)" % link.nmt_state
        self.stop_reason = "drive %d dropped out: %s" % (rod + 1, why)

    # -- telemetry -----------------------------------------------------------------------
    def telemetry(self):
        """The controller's state and counters, for the host (a fresh dict)."""
        return {
            "phase": PHASE_NAMES[self.phase],
            "cycles": self.cycles_run,
            "sync_cycles": self.master.cycle + 1,
            "stale_rods": self.stale_rods,
            "overruns": self.overruns,
            "resets": self.resets,
            "refused_resets": self.refused_resets,
            "rejected_frames": self.rejected_frames + self.master.rejected_frames,
            "ignored_frames": self.master.ignored_total(),
            "stop_code": self.supervisor.stop_code,
            "stop_rod": self.supervisor.stop_rod + 1 if self.supervisor.stop_rod >= 0 else 0,
            "stop_reason": self.stop_reason,
            "stop_category": self._stop_category(),
            "stop_categories": self._stop_categories(),
            "tracker": self.tracker.name,
        }

    def _stop_category(self):
        """IEC 60204-1 category of the latched stop (the most severe of its rods), or None."""
        if self.supervisor.stop_code == STOP_NONE:
            return None
        return min(self.supervisor.categories)

    def _stop_categories(self):
        """Per-rod categories when they differ (e.g. runaway: 0 on its rod, 2 on the
        others), else None."""
        cats = self.supervisor.categories
        if self.supervisor.stop_code == STOP_NONE or min(cats) == max(cats):
            return None
        return list(cats)

    def cycle_index(self):
        """Number of the last SYNC sent (0 for the first), the cycle the last control belongs to."""
        return self.master.cycle

    def tracking(self):
        """True while the last cycle ran the tracker (phase RUN)."""
        return self.phase == PHASE_RUN

    def reference_rods_um(self):
        """The four rod references of the last tracked cycle (um); the list is reused."""
        return self.refs.ref_um

    def reference_posture_urad(self):
        """The reference posture of the last cycle (alpha, beta, gamma), or None for
        references that are not postures."""
        return getattr(self.reference, "posture_urad", None)

    # -- the cycle ---------------------------------------------------------------------
    def _control(self):
        master = self.master
        meas = self.meas
        # measure
        self.stale_rods += meas.update(master, self.cycle_start_us)
        overruns_in_row = self.overruns_in_row
        self.overruns_in_row = 0
        # phase: the enable and reset sequences; in RUN, the supervisor's checks
        torques = self.torque_permille
        for rod in range(N):
            torques[rod] = 0
        controlwords = self.controlwords
        if self.phase == PHASE_RESET:
            self.phase = PHASE_ENABLE
        if self.phase == PHASE_STOPPED and self.reset_requested:
            self.reset_requested = False
            self.supervisor.observe(meas)
            if self.supervisor.cause_persists(meas):
                self.refused_resets += 1
                self.stop_reason = self._stop_text() + (
                    "; reset refused while the cause persists (%d refused)" % self.refused_resets
                )
            else:
                self._accept_reset()
        elif self.phase == PHASE_STOPPED:
            self.supervisor.observe(meas)
        elif self.phase == PHASE_ENABLE and self.supervisor.check_enabling(meas) != STOP_NONE:
            self._stop()
        elif self.phase == PHASE_ENABLE:
            for rod in range(N):
                controlwords[rod] = master.enable_controlword(rod)
            if master.all_enabled():
                self._start_run()
                self.supervisor.restart()
        elif self.phase == PHASE_RUN and self.supervisor.check(meas, overruns_in_row):
            self._stop()
        if self.phase == PHASE_RUN:
            # reference -> tracker -> limit
            refs = self.refs
            pos_um, vel_um_s, acc_um_s2 = self.reference.evaluate(self.cycle_start_us)
            refs.set_from_um(pos_um, vel_um_s, acc_um_s2)
            self.tracker.update(meas, refs, torques)
            self.supervisor.limit(torques, meas)
            for rod in range(N):
                controlwords[rod] = cia402.CONTROLWORD_ENABLE_OPERATION
        elif self.phase == PHASE_STOPPED:
            for rod in range(N):
                controlwords[rod] = self.supervisor.stop_controlword(rod, meas)
        self.cycles_run += 1
        # pack
        out = [pdo.pack_rpdo1(rod + 1, controlwords[rod], torques[rod]) for rod in range(N)]
        if self._emcy_out >= 0:
            code = self._emcy_out
            self._emcy_out = -1
            register = emcy.ERROR_REGISTER_BITS.get(code, emcy.ERR_REG_GENERIC) if code else 0
            out.append(emcy.emcy_frame(self.node_id, code, register))
        if self.observer is not None:
            self.observer(self)
        return out

    def _accept_reset(self):
        """The operator's reset, its cause gone: fault reset, then ENABLE again."""
        self.resets += 1
        self.supervisor.accept_reset(self.meas)  # stop_reason keeps the last stop's text
        self.phase = PHASE_RESET
        self._emcy_out = emcy.NO_ERROR  # STOPPED is only entered by _stop, with an EMCY
        for rod in range(N):
            self.controlwords[rod] = self.master.reset_controlword(rod)

    def _stop(self):
        """The supervisor latched a stop: STOPPED, the text, and one EMCY with its code."""
        self.phase = PHASE_STOPPED
        self.stop_reason = self._stop_text()
        code = STOP_EMCY.get(self.supervisor.stop_code, emcy.GENERIC)
        self._emcy_out = code

    def _start_run(self):
        self.phase = PHASE_RUN
        self.meas.restart(self.master)
        self.tracker.reset(self.meas)
        positions_um = []
        for rod in range(N):
            positions_um.append(units.inc_to_rod_length_um(self.meas.position_inc[rod]))
        self.reference.start(self.cycle_start_us, positions_um)

    def _fail_configuration(self):
        """The SDO set-up failed: FAILED (no NMT start, no SYNC) until an operator reset,
        with the text naming the drive, the object and what was wrong."""
        self.phase = PHASE_FAILED
        node, index, subindex, code = self.master.config_error
        self.sdo_failure = (node, index, subindex, code)
        self.supervisor.latch(STOP_SDO_SETUP_FAILED, node - 1)
        self.stop_reason = self.master.config_error_text()

    def _restart_wanted(self):
        """An operator reset boots the drives again in FAILED, and in STOPPED when a drive
        dropped out since the NMT start (a reset or a stop lost it its set-up, which only
        a new boot restores)."""
        if self.phase == PHASE_FAILED:
            return True
        return self.phase == PHASE_STOPPED and self.master.lost_drive() >= 0

    def _restart_configuration(self):
        """The way out of FAILED (an operator reset): NMT reset node to every drive at the
        next step, then the boot again from the start (boot-ups, SDO set-up, NMT start).
        stop_reason keeps the failure's text until a new stop replaces it."""
        self.master.restart()
        self.supervisor.clear()
        self.sdo_failure = None
        self.meas = RodMeasurements()  # nothing measured in the new boot yet
        self.control_pending = False
        self.overruns_in_row = 0
        self.reset_requested = False
        self.phase = PHASE_BOOT
        self._restart_pending = True
        self.restarts += 1

    def _stop_text(self):
        """The operator's text for the latched stop: code, rod and what is known of it."""
        sup = self.supervisor
        rod = sup.stop_rod
        if sup.stop_code == STOP_SDO_SETUP_FAILED:
            node, index, subindex, code = self.sdo_failure
            return "SDO set-up of drive %d failed at 0x%04X:%d (abort 0x%08X)" % (
                node,
                index,
                subindex,
                code,
            )
        if sup.stop_code == STOP_OVERRUN:
            return "%s: %d in all" % (STOP_TEXT[STOP_OVERRUN], self.overruns)
        if sup.stop_code == STOP_DRIVE_NOT_ENABLED or sup.stop_code == STOP_DRIVE_FAULT:
            state = self.master.drives[rod].state
            if sup.stop_code == STOP_DRIVE_FAULT:
                text = "drive %d in FAULT while enabling" % (rod + 1)
                if self.resets:
                    text += " (fault reset refused while its cause persists)"
            else:
                name = cia402.STATE_NAMES[state]
                text = "drive %d left OPERATION ENABLED (%s)" % (rod + 1, name)
            for _t, node, code in self.master.emcy_log:
                if node == rod + 1 and code != 0:
                    text += ", EMCY 0x%04X" % code
            return text
        meas = self.meas
        if sup.stop_code == STOP_FORCE_FIGHT or sup.stop_code == STOP_RANGE_OF_MOTION:
            posture = sup.posture
            a, b, g = posture.posture_urad
            axis = ""
            if posture.axis_over >= 0:
                axis = ("axial rotation", "flexion/extension", "lateral flexion")[posture.axis_over]
                axis = ", %s beyond its own limit" % axis
            return "%s (posture %d, %d, %d urad, range figure %d/1024%s, residual %d um)" % (
                STOP_TEXT[sup.stop_code],
                a,
                b,
                g,
                posture.rom_q30 >> 20,
                axis,
                posture.residual_um,
            )
        if sup.stop_code in (STOP_TORQUE_IMPLAUSIBLE, STOP_LOAD_CELL_MISMATCH, STOP_FROZEN_ENCODER):
            p = sup.plausibility
            text = (
                "rod %d: %s (torque actual %d per mille, off the command by %d; load cell off "
                "the torque's force by %d dN; velocity actual %d inc/s over %d unchanged "
                "positions)"
            )
            return text % (
                rod + 1,
                STOP_TEXT[sup.stop_code],
                meas.torque_actual_permille[rod],
                p.torque_error_permille[rod],
                p.force_error_dN[rod],
                p.run_speed_inc_s[rod],
                p.same_position[rod],
            )
        details = "position %d inc, velocity %d inc/s, force %d dN" % (
            meas.position_inc[rod],
            meas.velocity_inc_s[rod],
            meas.force_dN[rod],
        )
        if sup.stop_code == STOP_LOST_FEEDBACK:
            details = "%d stale cycles, heartbeat age %d us (-1: none heard)" % (
                meas.stale_cycles[rod],
                meas.heartbeat_age_us[rod],
            )
        return "rod %d: %s (%s)" % (rod + 1, STOP_TEXT[sup.stop_code], details)
