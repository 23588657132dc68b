"""Emulated CiA 402 drive (one per rod): a CANopen slave node with real behaviour.

A node like every other (protocol/node.py): frames in, `step(now_us)` out. It owns the
rod's power stage (hostsim/drive/power_stage.py), reads its motor from the plant, keeps an
object dictionary built from the spec (protocol/od.py) and runs CiA 402 device control
(hostsim/drive/device_control.py).

Communication (CiA 301):
- boot: silent for `boot_time_us`, then the boot-up message and PRE-OPERATIONAL; NMT
  start / stop / pre-operational / reset node / reset communication, to this node or all;
- SDO server (expedited) in PRE-OPERATIONAL and OPERATIONAL: every object of the spec,
  with CiA 301 abort codes; writes in PRE-OPERATIONAL only and within the spec's range
  (protocol/objects.py WRITE_RULE; `_guard_write` adds what a range cannot say: COB-ID
  rules, the heartbeat producer's node, 0x607D min below max); every accepted write is
  applied (COB-IDs of SYNC, EMCY, RPDO and TPDOs, 0x1019's SYNC length, timings, limits);
- heartbeat producer every 0x1017 ms; heartbeat consumer (0x1016): once the controller's
  first heartbeat has arrived, silence longer than the configured time is an error;
- SYNC (0x1005 COB-ID, with or without counter): TPDOs go out on the n-th SYNC of their
  transmission type (0x1800/0x1801 sub 2: 1..240) unless disabled (COB-ID bit 31);
  RPDO1 is synchronous: buffered, applied at the next SYNC; RPDO deadline (0x1400 sub 5)
  and SYNC loss (no SYNC for `sync_timeout_cycles` x 0x1006) are communication errors
  handled by the abort connection option 0x6007, and so is leaving NMT OPERATIONAL (stop,
  enter pre-operational) while the power stage is energised (EMCY 0x8100): no RPDO or
  SYNC can reach the device any more (CiA 402). NMT reset node / communication reboots
  the node, bridge off at once;
- EMCY on every error with its CiA code and error register, EMCY 0x0000 once reset.

Drive (CiA 402): cyclic synchronous torque (0x6060 = 10): target torque (per mille of
0x6076) limited by 0x6072, a current reference limited by 0x6073, the 48 V bus limit with
back-EMF; the drive's own limits fault it: rod force beyond 0x2011, position outside
0x607D or a quick stop from the present speed that would end outside it (protocol/objects.py
derives the margin). These checks, the RPDO deadline and braking to standstill run at each
SYNC and, while the power stage is energised, on the drive's own clock at least every
`limit_check_us`: a drive without SYNC still stops (the wake-ups send nothing but EMCY).

Sensors (hostsim/drive/sensors.py, owned by the drive and kept across NMT resets): encoder,
velocity, torque and load cell (with its bias and noise from the drive's rng, the load
cell's own stream, and the 0x2012 tare). At each SYNC the drive latches its feedback: the
encoder once for its limit check and TPDO1, then what the TPDOs due at that SYNC carry,
with the statusword of the state reached at that SYNC; `latched` keeps that record. Only
what goes out is read, so the load cell draws one noise sample per TPDO1 (and per SDO
upload of 0x2010). Host-side fault injection: `inject_fault(code, now_us)`,
`clear_fault(code)`. Malformed or unexpected frames are ignored and counted in
`rejected_frames`, by reason in `rejected_by_reason` (REJECT_* below says what
"unexpected" means for a drive that cannot know who sent a frame).
`telemetry()` gives the drive's state for reports in one dict.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from hostsim.drive import power_stage
from hostsim.drive.device_control import DeviceControl
from hostsim.drive.power_stage import PowerStage
from hostsim.drive.sensors import Encoder, LoadCell, TorqueSensor, VelocitySensor
from hostsim.plant.params import RATED_TORQUE_NM, MotorParams, PowerStageParams
from protocol import cia402, emcy, ids, nmt, objects, od, pdo, sdo
from protocol.frame import Frame

COB_ID_INVALID = 0x80000000
# CiA 301 restricted COB-IDs (NMT, node-id ranges of SYNC/EMCY's neighbours, SDO, LSS,
# heartbeat): no PDO, SYNC or EMCY of a drive may use them
RESTRICTED_COB_IDS = (
    (0x000, 0x07F),
    (0x101, 0x180),
    (0x581, 0x5FF),
    (0x601, 0x67F),
    (0x6E0, 0x6FF),
    (0x701, 0x77F),
    (0x780, 0x7FF),
)


def restricted_cob_id(can_id: int) -> bool:
    return any(low <= can_id <= high for low, high in RESTRICTED_COB_IDS)


STOPPED_SDO = nmt.STATE_STOPPED

# Why a frame was ignored (telemetry "rejected_by_reason"). CAN frames carry no source, so
# "unexpected" is what this drive is addressed by (NMT, SYNC, its SDO server, its RPDO,
# its heartbeat consumer's producer) but cannot take, and frames that carry one of this
# drive's own transmit identifiers (another node claims them). Frames addressed to other
# nodes, heartbeats of other producers included, are ordinary traffic on a shared bus: not
# counted. Nothing is answered but an SDO request (with its abort code, as CiA 301 asks).
REJECT_NOT_CLASSIC = "not_classic"  # remote, extended (29-bit) or CAN FD frame
REJECT_NMT = "nmt"  # NMT command of the wrong length, unknown command or node id > 127
REJECT_SYNC = "sync"  # SYNC whose length does not match 0x1019 (counter or none)
REJECT_SDO = "sdo"  # SDO request with an unknown or unsupported command specifier or length
REJECT_STOPPED = "sdo_while_stopped"  # SDO request in NMT STOPPED (no SDO there)
REJECT_RPDO_LENGTH = "rpdo_length"  # RPDO of the wrong length (EMCY 0x8210 once)
REJECT_NOT_OPERATIONAL = "rpdo_not_operational"  # RPDO outside NMT OPERATIONAL
REJECT_HEARTBEAT = "heartbeat"  # the consumer's producer sent a malformed heartbeat
REJECT_OWN_ID = "own_identifier"  # a frame with one of this drive's transmit COB-IDs
REJECT_EXCEPTION = "exception"  # a frame that raised inside the drive (a bug: never crash)
STAGE_MODE_NAMES = {
    power_stage.OFF: "off",
    power_stage.TORQUE: "torque",
    power_stage.BRAKE: "brake",
}


@dataclass
class DriveConfig:
    """What is not in the object dictionary: the emulation's own parameters."""

    boot_time_us: int = 20000
    sync_timeout_cycles: int = 3
    # while the power stage is energised, the drive runs its limit checks (rod force,
    # position, RPDO deadline, braking to standstill) at least this often on its own clock,
    # not only at SYNC; a multiple of the plant's sub-step (100 us) keeps the plant's
    # integration grid, so a healthy run's CAN log does not change
    limit_check_us: int = 1000
    standstill_rad_s: float = 2.0
    load_cell_noise_N: float = 0.5  # standard deviation of each reading
    load_cell_bias_N: float = 2.0  # standard deviation of each drive's fixed offset
    od_overrides: dict = field(default_factory=dict)  # {(index, sub): value}


class Cia402Drive:
    def __init__(
        self,
        node_id: int,
        rod: int,
        plant,
        rng: np.random.Generator,
        config: DriveConfig | None = None,
        motor: MotorParams | None = None,
        power: PowerStageParams | None = None,
    ):
        self.node_id = node_id
        self.name = "drive%d" % node_id
        self.rod = rod
        self.plant = plant
        self.config = config or DriveConfig()
        self.motor = motor or MotorParams()
        self.stage = PowerStage(power or PowerStageParams(), self.motor)
        plant.connect_power_stage(rod, self.stage)
        self.rejected_by_reason: dict[str, int] = {}  # REJECT_* -> frames ignored
        self.emcy_sent: list[tuple[int, int]] = []
        self._power_on(0, reset_application=True)
        # 0x608F is read-only: its value (the spec's or an override) is the encoder's for
        # the drive's life, so the sensors are built once, after the first dictionary
        inc_per_rev = self.inc_per_rev
        self.encoder = Encoder(inc_per_rev)
        self.velocity_sensor = VelocitySensor(inc_per_rev)
        self.torque_sensor = TorqueSensor(RATED_TORQUE_NM)
        self.load_cell = LoadCell(rng, self.config.load_cell_noise_N, self.config.load_cell_bias_N)

    # -- lifecycle -------------------------------------------------------------------
    def _power_on(self, now_us: int, reset_application: bool) -> None:
        if reset_application:
            self.od = od.ObjectDictionary(self.node_id)
            self.od.live = self._live_value
            self.od.guard = self._guard_write
            self.od.on_write = self._on_od_write
            for (index, sub), value in self.config.od_overrides.items():
                self.od.set(index, sub, value)
            self._read_parameters()
            self.device = DeviceControl(self.od)
            self.target_torque_permille = 0
            self.injected: set[int] = set()
        self.nmt_state = None  # initialising: silent until boot-up
        self.boot_due_us = now_us + (self.config.boot_time_us if reset_application else 1000)
        self.heartbeat_due_us: int | None = None
        self.pending_rpdo: tuple[int, int] | None = None
        self.last_rpdo_us: int | None = None
        self.last_sync_us: int | None = None
        self.consumer_last_us: int | None = None
        self.consumer_reported = False
        self.sync_pending = False
        self.sync_count = 0
        self.sync_echo = 0  # TPDO1 statusword bits 14-15: the last SYNC's counter, low bits
        self.last_check_us = now_us  # the last run of the limit checks (SYNC or own clock)
        self.outbox: list[Frame] = []
        self.wake_us: int | None = None
        self.pdo_length_error = False
        self._heartbeat_restart = False
        self.latched: dict | None = None  # feedback latched at the last SYNC that sent a TPDO
        self.stage.off()
        self._update_next_step()

    @property
    def cia402_state(self) -> int:
        return self.device.state

    # -- host-side fault injection -------------------------------------------------------
    def inject_fault(self, code: int, now_us: int) -> None:
        """A fault at now_us whose cause persists until clear_fault(code)."""
        self.injected.add(code)
        self.plant.advance_to(now_us)
        self.device.fault(code, persists=True)
        self._drive_power_stage()
        self.wake_us = now_us
        self._update_next_step()

    def clear_fault(self, code: int) -> None:
        self.injected.discard(code)
        self.device.clear_cause(code)

    def quick_stop(self, now_us: int) -> None:
        """The host's stop (a real-time run ending, a signal): the CiA 402 quick stop
        command, as if the controlword had asked for it (no effect outside OPERATION
        ENABLED); the drive then brakes to standstill on its own clock."""
        self.plant.advance_to(now_us)
        self.device.apply_controlword(cia402.CONTROLWORD_QUICK_STOP)
        self.pending_rpdo = None
        self._drive_power_stage()
        self.wake_us = now_us
        self._update_next_step()

    # -- node interface ----------------------------------------------------------------
    def receive(self, frame: Frame, now_us: int) -> bool:
        """Take a delivered frame; True if it gave the drive work for step(now_us)."""
        try:
            relevant = self._dispatch(frame, now_us)
        except Exception:  # a malformed frame must never take the node down
            self._reject(REJECT_EXCEPTION)
            relevant = True
        if relevant:
            self._update_next_step()
        return relevant

    def _reject(self, reason: str) -> None:
        self.rejected_by_reason[reason] = self.rejected_by_reason.get(reason, 0) + 1

    @property
    def rejected_frames(self) -> int:
        return sum(self.rejected_by_reason.values())

    def _dispatch(self, frame: Frame, now_us: int) -> bool:
        if not frame.is_classic_standard():
            self._reject(REJECT_NOT_CLASSIC)
            return False
        can_id = frame.can_id
        if can_id == ids.NMT:
            cmd = nmt.parse_command(frame)
            if cmd is None:
                self._reject(REJECT_NMT)
                return False
            if cmd[1] in (nmt.ALL_NODES, self.node_id):
                self._nmt_command(cmd[0], now_us)
                return True
            return False
        if self.nmt_state is None:
            return False  # still booting: nothing but NMT is heard
        if can_id == self.sync_cob_id:
            if len(frame.data) != self.sync_length:  # 0x1019 says with or without counter
                self._reject(REJECT_SYNC)
                return False
            if self.nmt_state == nmt.STATE_OPERATIONAL:
                self.sync_pending = True
                self.last_sync_us = now_us
                # the counter's low bits go back in TPDO1 (protocol/contract.py)
                self.sync_echo = (
                    (frame.data[0] & 3) << cia402.SW_SYNC_ECHO_SHIFT if frame.data else 0
                )
                return True
            return False
        if can_id == ids.sdo_rx_id(self.node_id):
            if self.nmt_state == STOPPED_SDO:
                self._reject(REJECT_STOPPED)
                return False
            response = sdo.serve(self.od, frame, self.node_id)
            if response is None:
                return False  # the client's abort: nothing to answer
            if response.data[0] == sdo.CS_ABORT and response.data[
                4:8
            ] == sdo.ABORT_COMMAND.to_bytes(4, "little"):
                self._reject(REJECT_SDO)  # answered, and counted: no such request
            self.outbox.append(response)
            return True
        if can_id == self.rpdo1_cob_id:
            values = pdo.unpack_rpdo1(frame)
            if values is None:
                self._reject(REJECT_RPDO_LENGTH)
                if not self.pdo_length_error:  # announced once until reset, not per frame
                    self.pdo_length_error = True
                    self.device.pending_emcy.append(emcy.PDO_LENGTH_ERROR)
                    self.wake_us = now_us
                    return True
            elif self.nmt_state == nmt.STATE_OPERATIONAL:
                self.pending_rpdo = values
                self.last_rpdo_us = now_us
            else:
                self._reject(REJECT_NOT_OPERATIONAL)  # CiA 301: no PDO outside OPERATIONAL
            return False  # applied at the next SYNC: nothing to do now
        if self.consumer_us and can_id == ids.heartbeat_id(self.consumer_node):
            if nmt.parse_heartbeat(frame) is None:
                self._reject(REJECT_HEARTBEAT)
                return False
            self.consumer_last_us = now_us
            self.consumer_reported = False
            return True  # the consumer deadline moved
        if can_id in self.own_tx_ids:
            self._reject(REJECT_OWN_ID)  # another node sends with this drive's identifiers
        return False

    def _cob_id(self, comm_index: int) -> int:
        cob = self.od.get(comm_index, 1)
        return -1 if cob & COB_ID_INVALID else cob & 0x7FF

    def _nmt_command(self, command: int, now_us: int) -> None:
        if command == nmt.CMD_RESET_NODE:
            self._power_on(now_us, reset_application=True)
            return
        if command == nmt.CMD_RESET_COMMUNICATION:
            self._power_on(now_us, reset_application=False)
            return
        if self.nmt_state is None:
            return
        was_operational = self.nmt_state == nmt.STATE_OPERATIONAL
        if command == nmt.CMD_START:
            self.nmt_state = nmt.STATE_OPERATIONAL
        elif command == nmt.CMD_STOP:
            self.nmt_state = nmt.STATE_STOPPED
        elif command == nmt.CMD_ENTER_PRE_OPERATIONAL:
            self.nmt_state = nmt.STATE_PRE_OPERATIONAL
        if was_operational and self.nmt_state != nmt.STATE_OPERATIONAL:
            # no more RPDO or SYNC will reach the device: CiA 402 handles leaving
            # OPERATIONAL through the abort connection option 0x6007, as a lost controller
            self.pending_rpdo = None
            self.last_sync_us = None
            if self.stage.mode != power_stage.OFF:
                self.plant.advance_to(now_us)
                self.device.communication_error(emcy.COMMUNICATION)
                self._drive_power_stage()
                self.last_check_us = now_us
            self.wake_us = now_us  # announce it now

    def next_step_us(self) -> int | None:
        return self._next_us

    def _update_next_step(self) -> None:
        self._next_us = self._compute_next_step()

    def _compute_next_step(self) -> int | None:
        if self.nmt_state is None:
            return self.boot_due_us
        t = self.heartbeat_due_us
        if self.wake_us is not None and (t is None or self.wake_us < t):
            t = self.wake_us
        deadline = self._consumer_deadline_us()
        if deadline is not None and (t is None or deadline < t):
            t = deadline
        deadline = self._sync_deadline_us()
        if deadline is not None and (t is None or deadline < t):
            t = deadline
        if self.stage.mode != power_stage.OFF:
            check = self.last_check_us + self.config.limit_check_us
            if t is None or check < t:
                t = check
        return t

    def _consumer_deadline_us(self) -> int | None:
        if not self.consumer_us or self.consumer_last_us is None or self.consumer_reported:
            return None
        return self.consumer_last_us + self.consumer_us + 1

    def _sync_deadline_us(self) -> int | None:
        if self.nmt_state != nmt.STATE_OPERATIONAL or self.last_sync_us is None:
            return None
        if self.device.state != cia402.OPERATION_ENABLED:
            return None
        return self.last_sync_us + self.sync_timeout_us + 1

    def step(self, now_us: int) -> list[Frame]:
        out = self._step(now_us)
        self._update_next_step()
        return out

    def _step(self, now_us: int) -> list[Frame]:
        out = self.outbox
        self.outbox = []
        self.wake_us = None
        if self.nmt_state is None:
            if now_us >= self.boot_due_us:
                self.nmt_state = nmt.STATE_PRE_OPERATIONAL
                self.device.self_test_done()
                out.append(nmt.heartbeat_frame(self.node_id, nmt.STATE_BOOTUP))
                self._schedule_heartbeat(now_us)
            return out
        if self._heartbeat_restart:
            self._heartbeat_restart = False
            self._schedule_heartbeat(now_us)
        if self.sync_pending:
            self.sync_pending = False
            out.extend(self._on_sync(now_us))
        elif (
            self.stage.mode != power_stage.OFF
            and now_us >= self.last_check_us + self.config.limit_check_us
        ):
            self._own_clock_check(now_us)  # no SYNC lately: the drive looks for itself
        deadline = self._consumer_deadline_us()
        if deadline is not None and now_us >= deadline:
            self.consumer_reported = True
            self.plant.advance_to(now_us)
            self.device.communication_error(emcy.HEARTBEAT_ERROR)
            self._drive_power_stage()
        deadline = self._sync_deadline_us()
        if deadline is not None and now_us >= deadline:
            self.last_sync_us = None
            self.plant.advance_to(now_us)
            self.device.communication_error(emcy.SYNC_ERROR)
            self._drive_power_stage()
        if self.heartbeat_due_us is not None and now_us >= self.heartbeat_due_us:
            out.append(nmt.heartbeat_frame(self.node_id, self.nmt_state))
            self._schedule_heartbeat(now_us)
        out.extend(self._announce_emcy(now_us))
        return out

    def _schedule_heartbeat(self, now_us: int) -> None:
        period = self.heartbeat_period_us
        self.heartbeat_due_us = now_us + period if period else None

    # -- cyclic work -------------------------------------------------------------------
    def _on_sync(self, now_us: int) -> list[Frame]:
        self.plant.advance_to(now_us)
        position_inc = self.position_inc()  # one reading: the limit check and TPDO1 agree
        out: list[Frame] = []
        self.sync_count += 1
        device = self.device
        self._check_rpdo_deadline(now_us)
        if self.pending_rpdo is not None:
            controlword, torque = self.pending_rpdo
            self.pending_rpdo = None
            device.apply_controlword(controlword)
            self.target_torque_permille = torque
        self._check_limits(position_inc)
        if device.braking and self._at_standstill():
            device.at_standstill()
        self._drive_power_stage()
        self.last_check_us = now_us
        out.extend(self._announce_emcy(now_us))
        every1, every2 = self.tpdo_every_n_sync
        tpdo1 = every1 and self.sync_count % every1 == 0
        tpdo2 = every2 and self.sync_count % every2 == 0
        if tpdo1 or tpdo2:
            out.extend(self._latch(now_us, position_inc, tpdo1, tpdo2))
        return out

    def _own_clock_check(self, now_us: int) -> None:
        """The SYNC-driven checks without a SYNC: nothing is latched, nothing is sent but
        the EMCY of what they find (at the end of the step).

        The plant is brought to now_us unless something else (a SYNC, the runner) has
        advanced it since the last check: its state is then at most limit_check_us old,
        and not splitting its sub-steps keeps a healthy run's integration, hence its CAN
        log, what it was without these checks.
        """
        if self.plant.now_us <= self.last_check_us:
            self.plant.advance_to(now_us)
        self._check_rpdo_deadline(now_us)
        self._check_limits(self.position_inc())
        if self.device.braking and self._at_standstill():
            self.device.at_standstill()
        self._drive_power_stage()
        self.last_check_us = now_us

    def _check_rpdo_deadline(self, now_us: int) -> None:
        deadline_us = self.rpdo_deadline_us
        if (
            deadline_us
            and self.nmt_state == nmt.STATE_OPERATIONAL
            and self.device.state == cia402.OPERATION_ENABLED
            and (self.last_rpdo_us is None or now_us - self.last_rpdo_us > deadline_us)
        ):
            self.last_rpdo_us = now_us  # one report per lapse, not one per cycle
            self.device.communication_error(emcy.RPDO_TIMEOUT)

    def _latch(self, now_us: int, position_inc: int, tpdo1: bool, tpdo2: bool) -> list[Frame]:
        """Latch the feedback the TPDOs due at this SYNC carry and build them from it.

        Only what goes out is read: the load cell's noise stream advances once per TPDO1.
        """
        device = self.device
        statusword = self.statusword()
        latched = {
            "time_us": now_us,
            "state": device.state,
            "statusword": statusword,
            "error_code": device.error_code,
        }
        frames = []
        cob1, cob2 = self.tpdo_cob_ids  # 0x1800:1, 0x1801:1 (valid: the transmission is due)
        if tpdo1:
            force_dN = self._force_dN()
            latched["position_inc"] = position_inc
            latched["force_dN"] = force_dN
            echoed = statusword | self.sync_echo
            frame = pdo.pack_tpdo1(self.node_id, echoed, position_inc, force_dN)
            frames.append(frame if frame.can_id == cob1 else Frame(cob1, frame.data))
        if tpdo2:
            velocity = latched["velocity_inc_s"] = self._velocity_inc_s()
            torque = latched["torque_permille"] = self._torque_permille()
            frame = pdo.pack_tpdo2(self.node_id, velocity, torque, device.error_code)
            frames.append(frame if frame.can_id == cob2 else Frame(cob2, frame.data))
        self.latched = latched
        return frames

    def _check_limits(self, position_inc: int) -> None:
        device = self.device
        force_limit_dN = self.od.get(0x2011)
        force_dN = abs(self.plant.rod_force_N(self.rod)) * 10
        if force_dN > force_limit_dN:
            device.fault(emcy.ROD_FORCE_LIMIT)
        if device.state != cia402.OPERATION_ENABLED:
            return
        low_inc = self.od.get(0x607D, 1)
        high_inc = self.od.get(0x607D, 2)
        # braking-distance aware (protocol/objects.py, POSITION_REACTION_US): where a quick
        # stop from the present speed would end must lie inside the limits too
        speed_inc_s = self.plant.motor_speed_rad_s(self.rod) * self.inc_per_rev / (2 * math.pi)
        stop_inc = (
            position_inc
            + speed_inc_s * abs(speed_inc_s) / (2 * self.od.get(0x6085))
            + speed_inc_s * objects.POSITION_REACTION_US * 1e-6
        )
        if not (low_inc <= position_inc <= high_inc and low_inc <= stop_inc <= high_inc):
            device.fault(emcy.POSITION_LIMIT)

    def _announce_emcy(self, now_us: int) -> list[Frame]:
        frames = []
        for code in self.device.take_emcy():
            register = 0
            if code != emcy.NO_ERROR:
                register = self.device.error_register() | emcy.ERROR_REGISTER_BITS.get(code, 1)
            frame = emcy.emcy_frame(self.node_id, code, register, self.device.state)
            if frame.can_id != self.emcy_cob_id:
                frame = Frame(self.emcy_cob_id, frame.data)  # 0x1014 moved it
            frames.append(frame)
            self.emcy_sent.append((now_us, code))
        if frames:
            self.od.set(0x1001, 0, self.device.error_register())
            self.od.set(0x603F, 0, self.device.error_code)
        return frames

    def _at_standstill(self) -> bool:
        return abs(self.plant.motor_speed_rad_s(self.rod)) < self.config.standstill_rad_s

    def _drive_power_stage(self) -> None:
        device = self.device
        rated_current_A = self.od.get(0x6075) * 1e-3
        self.stage.current_limit_A = self.od.get(0x6073) * 1e-3 * rated_current_A
        if device.state == cia402.OPERATION_ENABLED and device.controlword & cia402.CW_HALT:
            self._brake()  # halt: stay enabled, brake along the quick stop ramp, hold
        elif device.state == cia402.OPERATION_ENABLED:
            limit = self.od.get(0x6072)
            target = self.target_torque_permille
            permille = max(-limit, min(limit, target))
            self.stage.command_torque(permille * 1e-3 * RATED_TORQUE_NM)
            if permille != target:
                self.stage.limited = True
        elif device.braking:
            self._brake()
        else:
            self.stage.off()

    def _brake(self) -> None:
        decel_rad_s2 = self.od.get(0x6085) * 2 * math.pi / self.inc_per_rev
        self.stage.brake(self.plant.motor_speed_rad_s(self.rod), decel_rad_s2)

    # -- object dictionary hooks ---------------------------------------------------------
    def _read_parameters(self) -> None:
        """Cache what the cyclic path reads, so that it does not look it up every time."""
        get = self.od.get
        self.sync_cob_id = get(0x1005) & 0x7FF
        self.sync_length = 1 if get(0x1019) else 0  # with or without the counter byte
        self.emcy_cob_id = get(0x1014) & 0x7FF
        self.rpdo1_cob_id = self._cob_id(0x1400)
        self.tpdo_cob_ids = (self._cob_id(0x1800), self._cob_id(0x1801))
        self.own_tx_ids = (
            *self.tpdo_cob_ids,
            self.emcy_cob_id,
            ids.sdo_tx_id(self.node_id),
            ids.heartbeat_id(self.node_id),
        )
        self.rpdo_deadline_us = get(0x1400, 5) * 1000
        consumer = get(0x1016, 1)
        self.consumer_us = (consumer & 0xFFFF) * 1000
        self.consumer_node = (consumer >> 16) & 0x7F
        self.heartbeat_period_us = get(0x1017) * 1000
        self.sync_timeout_us = self.config.sync_timeout_cycles * get(0x1006)
        # TPDO1, TPDO2: sent on every n-th SYNC (transmission type 1..240), 0 for never
        self.tpdo_every_n_sync = tuple(
            get(comm, 2) if self._cob_id(comm) >= 0 and 1 <= get(comm, 2) <= 240 else 0
            for comm in (0x1800, 0x1801)
        )
        self.inc_per_rev = get(0x608F, 1)
        # the identifiers receive() acts on (or rejects as its own); the lockstep runner
        # hands the drive only these, and every frame that is not classic standard
        rx = {ids.NMT, self.sync_cob_id, ids.sdo_rx_id(self.node_id), *self.own_tx_ids}
        rx.add(self.rpdo1_cob_id)
        if self.consumer_us:
            rx.add(ids.heartbeat_id(self.consumer_node))
        self.rx_ids = frozenset(rx)

    def _on_od_write(self, index: int, subindex: int, value: int) -> None:
        self._read_parameters()
        if index == 0x1017 and self.nmt_state is not None:
            self.heartbeat_due_us = None  # rescheduled from the next step on
            self._heartbeat_restart = True

    def _live_value(self, index: int, subindex: int):
        if index == 0x6041:
            return self.statusword()
        if index == 0x6064:
            return self.position_inc()
        if index == 0x606C:
            return self._velocity_inc_s()
        if index == 0x6077:
            return self._torque_permille()
        if index == 0x6061:
            return self.od.get(0x6060)
        if index == 0x6071:
            return self.target_torque_permille  # the last one an RPDO brought
        if index == 0x2010:
            return self._force_dN()
        return None

    def _guard_write(self, index: int, subindex: int, value: int) -> int:
        """What the spec's range cannot say (protocol/objects.py, WRITE_RULE)."""
        if index in (0x6040, 0x6071):
            return sdo.ABORT_DEVICE_STATE  # the controlword and the torque come by RPDO only
        if self.nmt_state != nmt.STATE_PRE_OPERATIONAL:
            return sdo.ABORT_DEVICE_STATE  # every parameter is set before NMT start
        if (index, subindex) in ((0x1400, 1), (0x1800, 1), (0x1801, 1)):
            old = self.od.get(index, 1)
            if not value & COB_ID_INVALID and restricted_cob_id(value & 0x7FF):
                return sdo.ABORT_VALUE_RANGE
            if not (old | value) & COB_ID_INVALID and old != value:
                return sdo.ABORT_VALUE_RANGE  # CiA 301: through "not valid" only
        elif index in (0x1005, 0x1014) and restricted_cob_id(value):
            return sdo.ABORT_VALUE_RANGE
        elif (index, subindex) == (0x1016, 1) and value & 0xFFFF:
            producer = value >> 16
            if not 1 <= producer <= 127 or producer == self.node_id:
                return sdo.ABORT_VALUE_RANGE
        elif index == 0x607D:
            low, high = self.od.get(0x607D, 1), self.od.get(0x607D, 2)
            if subindex == 1:
                low = value
            else:
                high = value
            if low >= high:
                return sdo.ABORT_MAX_BELOW_MIN
        return 0

    # -- sensors -------------------------------------------------------------------------
    def statusword(self) -> int:
        word = self.device.statusword(self.stage.limited)
        if (
            self.device.state == cia402.OPERATION_ENABLED
            and self.device.controlword & cia402.CW_HALT
            and self._at_standstill()
        ):
            word |= cia402.SW_TARGET_REACHED  # halted and at rest
        return word

    def position_inc(self) -> int:
        return self.encoder.read(self.plant.motor_angle_rad(self.rod))

    def _force_dN(self) -> int:
        return self.load_cell.read(self.plant.rod_force_N(self.rod), self.od.get(0x2012))

    def _velocity_inc_s(self) -> int:
        return self.velocity_sensor.read(self.plant.motor_speed_rad_s(self.rod))

    def _torque_permille(self) -> int:
        return self.torque_sensor.read(self.plant.motor_torque_Nm(self.rod))

    # -- telemetry -----------------------------------------------------------------------
    def telemetry(self) -> dict:
        """The drive's state for reports and runners, without reaching into attributes.

        statusword is the present one; `latched` is the feedback record of the last SYNC
        that sent a TPDO (None before the first; its state is the protocol.cia402 number,
        its other keys the TPDOs' fields it carried). Codes are CiA 301 EMCY codes.
        """
        device = self.device
        return {
            "node_id": self.node_id,
            "name": self.name,
            "nmt_state": nmt.STATE_NAMES.get(self.nmt_state, "initialising"),
            "cia402_state": cia402.STATE_NAMES[device.state],
            "statusword": self.statusword(),
            "error_code": device.error_code,
            "error_register": device.error_register(),
            "fault_code": device.fault_code,
            "warning_code": device.warning_code,
            "persisting_faults": sorted(device.persisting),
            "emcy_sent": list(self.emcy_sent),
            "rejected_frames": self.rejected_frames,
            "rejected_by_reason": dict(self.rejected_by_reason),
            "sync_count": self.sync_count,
            "power_stage": STAGE_MODE_NAMES[self.stage.mode],
            "internal_limit": self.stage.limited,
            "sensor_faults": [
                name
                for name, sensor in (
                    ("encoder", self.encoder),
                    ("velocity", self.velocity_sensor),
                    ("torque", self.torque_sensor),
                    ("load_cell", self.load_cell),
                )
                if sensor.fault is not None
            ],
            "latched": None if self.latched is None else dict(self.latched),
        }
