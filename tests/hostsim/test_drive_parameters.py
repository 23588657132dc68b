"""The drive's parameters over SDO: written in PRE-OPERATIONAL only, within their declared
range (protocol/objects.py), with the CiA 301 abort code otherwise, and every accepted write
is applied (each one is seen doing what it says)."""

import math

import numpy as np
import pytest

from hostsim.drive import power_stage
from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.independent import IndependentRodPlant
from protocol import cia402, emcy, ids, nmt, objects, od, pdo, sdo
from protocol.frame import Frame

S = cia402
NODE = 1
WRITABLE = [
    (e.index, e.subindex)
    for e in objects.ENTRIES
    if e.access == objects.RW and e.index not in (0x6040, 0x6071)
]


class Bench:
    """One drive, booted and left in PRE-OPERATIONAL; SDO, NMT, RPDO and SYNC by hand."""

    def __init__(self, config=None):
        self.plant = IndependentRodPlant()
        self.drive = Cia402Drive(
            NODE, 0, self.plant, np.random.default_rng(0), config or DriveConfig()
        )
        self.t = self.drive.config.boot_time_us
        self.frames = list(self.drive.step(self.t))

    def send(self, frame):
        self.t += 100
        self.drive.receive(frame, self.t)
        out = self.drive.step(self.t)
        self.frames += out
        return out

    def write(self, index, subindex, value):
        """Expedited download of value; 0 if accepted, else the abort code."""
        e = objects.entry(index, subindex)
        data = value.to_bytes(e.size, "little", signed=value < 0)
        out = self.send(sdo.download_request(NODE, index, subindex, data))
        kind, r_index, r_sub, payload = sdo.parse_response(out[0])
        assert (r_index, r_sub) == (index, subindex)
        if kind == sdo.RESPONSE_ABORT:
            return payload
        assert kind == sdo.RESPONSE_DOWNLOAD
        return 0

    def read(self, index, subindex=0):
        out = self.send(sdo.upload_request(NODE, index, subindex))
        return od.decode(index, subindex, sdo.parse_response(out[0])[3])

    def start(self):
        self.send(nmt.command_frame(nmt.CMD_START, NODE))
        return self

    def cycle(self, controlword=None, torque=0, sync=None):
        sync = Frame(ids.SYNC) if sync is None else sync
        if controlword is not None:
            self.drive.receive(pdo.pack_rpdo1(NODE, controlword, torque), self.t + 1000)
        self.t += 2000
        self.drive.receive(sync, self.t)
        out = self.drive.step(self.t)
        self.frames += out
        return out

    def enable(self):
        for cw in (0x06, 0x07, 0x0F):
            self.cycle(cw)
        assert self.drive.cia402_state == S.OPERATION_ENABLED
        return self

    def emcy_codes(self, can_id=None):
        can_id = ids.emcy_id(NODE) if can_id is None else can_id
        return [emcy.parse_emcy(f)[0] for f in self.frames if f.can_id == can_id]


# -- state and range ------------------------------------------------------------------------
@pytest.mark.parametrize("key", WRITABLE, ids=["0x%04X:%d" % k for k in WRITABLE])
def test_every_parameter_is_written_in_pre_operational_only(key):
    value = Bench().drive.od.get(*key)  # its own value: in range whatever the object
    bench = Bench().start()
    assert bench.write(*key, value) == sdo.ABORT_DEVICE_STATE
    bench.send(nmt.command_frame(nmt.CMD_ENTER_PRE_OPERATIONAL, NODE))
    assert bench.write(*key, value) == 0


@pytest.mark.parametrize("index", [0x6040, 0x6071])
def test_controlword_and_target_torque_come_by_rpdo_only(index):
    bench = Bench()
    assert bench.write(index, 0, 0) == sdo.ABORT_DEVICE_STATE
    bench.start().enable()
    bench.cycle(0x0F, 700)
    assert bench.read(0x6071) == 700  # the target the drive follows, not a stored number


HIGH, LOW, RANGE = sdo.ABORT_VALUE_HIGH, sdo.ABORT_VALUE_LOW, sdo.ABORT_VALUE_RANGE
REFUSED = [
    (0x6085, 0, 0, LOW),  # a quick stop that never decelerates
    (0x6085, 0, objects.QUICK_STOP_DECEL_MIN_INC_S2 - 1, LOW),
    (0x6085, 0, objects.QUICK_STOP_DECEL_MAX_INC_S2 + 1, HIGH),
    (0x6007, 0, 0, LOW),  # no reaction to a lost controller
    (0x6072, 0, 3001, HIGH),
    (0x6073, 0, 65535, HIGH),
    (0x607D, 1, -1, LOW),
    (0x607D, 2, objects.STROKE_INC + 1, HIGH),
    (0x607D, 1, objects.POSITION_LIMIT_MAX_INC, sdo.ABORT_MAX_BELOW_MIN),
    (0x607D, 2, objects.POSITION_LIMIT_MIN_INC - 1, sdo.ABORT_MAX_BELOW_MIN),
    (0x605A, 0, 1, RANGE),  # slow-down ramp: not implemented
    (0x605A, 0, 3, RANGE),
    (0x605A, 0, 5, RANGE),
    (0x605A, 0, 7, HIGH),
    (0x605E, 0, 1, RANGE),
    (0x1006, 0, 0, LOW),  # no SYNC monitoring
    (0x1006, 0, objects.CYCLE_MAX_US + 1, HIGH),
    (0x1017, 0, 5, RANGE),  # 0 (off) or 10..1000 ms
    (0x1005, 0, 0x40000080, HIGH),  # the drive does not produce SYNC
    (0x1005, 0, 0x701, RANGE),  # a heartbeat identifier
    (0x1014, 0, 0x80000081, HIGH),  # EMCY cannot be switched off
    (0x1016, 1, (NODE << 16) | 50, RANGE),  # its own heartbeat
    (0x1016, 1, 50, RANGE),  # node 0
    (0x1019, 0, 1, RANGE),
    (0x1400, 2, 255, HIGH),  # event-driven RPDO: not implemented
    (0x1400, 5, 0, LOW),  # RPDO deadline off
    (0x1400, 1, ids.rpdo1_id(NODE) + 1, RANGE),  # a valid PDO's COB-ID changes via invalid
    (0x1800, 2, 0, LOW),
    (0x1800, 3, 10, HIGH),
    (0x1801, 5, 100, HIGH),
    (0x2011, 0, objects.ROD_FORCE_LIMIT_MAX_DN + 1, HIGH),
    (0x2012, 0, -objects.LOAD_CELL_TARE_MAX_DN - 1, LOW),
    (0x6060, 0, 9, LOW),
]


@pytest.mark.parametrize(
    "index, subindex, value, code", REFUSED, ids=["0x%04X:%d=%d" % r[:3] for r in REFUSED]
)
def test_values_outside_the_declared_range_get_the_cia301_abort(index, subindex, value, code):
    bench = Bench()
    before = bench.drive.od.get(index, subindex)
    assert bench.write(index, subindex, value) == code
    assert bench.drive.od.get(index, subindex) == before


def test_a_pdo_cob_id_moves_through_not_valid_and_never_onto_a_reserved_identifier():
    bench = Bench()
    assert bench.write(0x1800, 1, 0x80000181) == 0
    assert bench.write(0x1800, 1, 0x702) == RANGE  # heartbeat of node 2
    assert bench.write(0x1800, 1, 0x190) == 0


def test_declared_ranges_reach_the_eds():
    text = (objects.entry(0x6085).minimum, objects.entry(0x6085).maximum)
    assert text == (objects.QUICK_STOP_DECEL_MIN_INC_S2, objects.QUICK_STOP_DECEL_MAX_INC_S2)
    from protocol import gen_eds

    eds = gen_eds.eds_text()
    block = eds.split("[6085]")[1].split("[")[0]
    assert "LowLimit=%d" % objects.QUICK_STOP_DECEL_MIN_INC_S2 in block
    assert "HighLimit=%d" % objects.QUICK_STOP_DECEL_MAX_INC_S2 in block


# -- every accepted write is applied ----------------------------------------------------------
def _running(bench, torque=1500, cycles=40):
    bench.start().enable()
    for _ in range(cycles):
        bench.cycle(0x0F, torque)
    return bench


def test_max_torque_0x6072_caps_the_torque():
    bench = Bench()
    assert bench.write(0x6072, 0, 1000) == 0
    _running(bench, 2500, 2)
    assert bench.drive.stage.current_ref_A == pytest.approx(0.094 / 53.8e-3)


def test_max_current_0x6073_caps_the_current():
    bench = Bench()
    assert bench.write(0x6073, 0, 500) == 0
    _running(bench, 2500, 2)
    assert bench.drive.stage.current_limit_A == pytest.approx(0.5 * 1.74)
    assert bench.drive.stage.current_ref_A == pytest.approx(0.5 * 1.74)


def test_position_limits_0x607D_fault_the_drive():
    bench = Bench()
    position = bench.read(0x6064)
    assert bench.write(0x607D, 2, position + 20000) == 0  # 2.4 mm ahead
    _running(bench, 1500, 200)
    assert emcy.POSITION_LIMIT in bench.emcy_codes()
    assert bench.plant.rod_length_m(0) * 1e6 < 165000 + (position + 20000) * 125 / 1024


def test_quick_stop_deceleration_0x6085_is_the_brake_ramp():
    bench = Bench()
    assert bench.write(0x6085, 0, 12288000) == 0  # 1.5 m/s^2
    _running(bench)
    bench.cycle(0x02)
    assert bench.drive.stage.mode == power_stage.BRAKE
    m_per_rad = 0.002 / (2 * math.pi)
    assert bench.drive.stage.brake_decel_rad_s2 * m_per_rad == pytest.approx(1.5)


@pytest.mark.parametrize(
    "option, end_state",
    [(0, S.SWITCH_ON_DISABLED), (2, S.SWITCH_ON_DISABLED), (6, S.QUICK_STOP_ACTIVE)],
)
def test_quick_stop_option_0x605A(option, end_state):
    bench = Bench()
    assert bench.write(0x605A, 0, option) == 0
    _running(bench)
    bench.cycle(0x02)
    if option == 0:
        assert bench.drive.stage.mode == power_stage.OFF  # no braking: torque off at once
    for _ in range(200):
        bench.cycle(0x02)
    assert bench.drive.cia402_state == end_state


def test_fault_reaction_option_0x605E():
    bench = Bench()
    assert bench.write(0x605E, 0, 0) == 0
    _running(bench)
    bench.drive.inject_fault(emcy.OVER_CURRENT, bench.t)
    assert bench.drive.cia402_state == S.FAULT  # no braking
    bench = _running(Bench())
    bench.drive.inject_fault(emcy.OVER_CURRENT, bench.t)
    assert bench.drive.cia402_state == S.FAULT_REACTION_ACTIVE  # default 2: brakes first


@pytest.mark.parametrize("option, state", [(1, S.FAULT_REACTION_ACTIVE), (2, S.SWITCH_ON_DISABLED)])
def test_abort_connection_option_0x6007(option, state):
    bench = Bench()
    assert bench.write(0x6007, 0, option) == 0
    _running(bench)
    bench.send(nmt.command_frame(nmt.CMD_STOP, NODE))
    assert bench.drive.cia402_state == state


def test_heartbeat_consumer_0x1016():
    bench = Bench()
    assert bench.write(0x1016, 1, (0x10 << 16) | 30) == 0
    _running(bench, 0, 1)
    bench.drive.receive(nmt.heartbeat_frame(0x10, nmt.STATE_OPERATIONAL), bench.t)
    t_beat = bench.t
    while bench.t < t_beat + 40_000:
        bench.cycle(0x0F)
    assert emcy.HEARTBEAT_ERROR in bench.emcy_codes()


def _heartbeats(bench, for_us):
    """Step the drive on its own timers for for_us; the times of its heartbeats."""
    t_end = bench.t + for_us
    beats = []
    while bench.t < t_end:
        due = bench.drive.next_step_us()
        if due is None:
            break
        bench.t = due
        beats += [bench.t for f in bench.drive.step(bench.t) if f.can_id == ids.heartbeat_id(1)]
    return beats


def test_producer_heartbeat_0x1017():
    bench = Bench()
    assert bench.write(0x1017, 0, 20) == 0
    beats = _heartbeats(bench, 100_000)
    assert [b - a for a, b in zip(beats, beats[1:], strict=False)] == [20_000] * (len(beats) - 1)
    assert len(beats) >= 4


def test_producer_heartbeat_0_is_off():
    bench = Bench()
    assert bench.write(0x1017, 0, 0) == 0
    assert _heartbeats(bench, 300_000) == []


def test_communication_cycle_0x1006_sets_the_sync_loss_time():
    bench = Bench()
    assert bench.write(0x1006, 0, 10_000) == 0
    assert bench.write(0x1400, 5, 50) == 0  # 5 cycles of 10 ms
    _running(bench, 0, 1)
    t_sync = bench.t
    while not bench.emcy_codes():
        bench.t = bench.drive.next_step_us()
        bench.frames += bench.drive.step(bench.t)
    assert bench.emcy_codes() == [emcy.SYNC_ERROR]
    assert bench.t == t_sync + 3 * 10_000 + 1


def test_sync_cob_id_0x1005_and_counter_0x1019():
    bench = Bench()
    assert bench.write(0x1005, 0, 0x100) == 0
    assert bench.write(0x1019, 0, 10) == 0
    bench.start()
    bench.cycle(sync=Frame(0x100, b"\x01"))
    assert bench.drive.sync_count == 1
    rejected = bench.drive.rejected_frames
    bench.cycle(sync=Frame(0x100))  # no counter: not this network's SYNC
    bench.cycle(sync=Frame(ids.SYNC, b"\x02"))  # the old identifier is nothing now
    assert bench.drive.sync_count == 1
    assert bench.drive.rejected_frames == rejected + 1


def test_emcy_cob_id_0x1014():
    bench = Bench()
    assert bench.write(0x1014, 0, 0x0A1) == 0
    _running(bench, 0, 1)
    bench.drive.inject_fault(emcy.OVER_CURRENT, bench.t)
    bench.frames += bench.drive.step(bench.t)
    assert bench.emcy_codes(0x0A1) == [emcy.OVER_CURRENT]
    assert bench.emcy_codes() == []


def test_rpdo_cob_id_0x1400_and_deadline():
    bench = Bench()
    assert bench.write(0x1400, 1, 0x80000201) == 0
    assert bench.write(0x1400, 1, 0x211) == 0
    assert bench.write(0x1400, 2, 0) == 0  # synchronous whatever 0..240: next SYNC
    assert bench.write(0x1400, 5, 30) == 0
    bench.start()
    for cw in (0x06, 0x07, 0x0F):
        t_rpdo = bench.t + 500
        bench.drive.receive(Frame(0x211, pdo.pack_rpdo1(NODE, cw, 0).data), t_rpdo)
        bench.cycle()
    assert bench.drive.cia402_state == S.OPERATION_ENABLED
    bench.cycle(0x00)  # on the old identifier: ignored
    assert bench.drive.cia402_state == S.OPERATION_ENABLED
    while emcy.RPDO_TIMEOUT not in bench.emcy_codes():
        bench.cycle()
    assert t_rpdo + 30_000 < bench.t <= t_rpdo + 32_000


@pytest.mark.parametrize("comm", [0x1800, 0x1801])
def test_tpdo_cob_id_and_transmission_type(comm):
    bench = Bench()
    new_id = 0x1A1 if comm == 0x1800 else 0x2A1
    old_id = bench.drive.od.get(comm, 1)
    assert bench.write(comm, 1, 0x80000000 | old_id) == 0
    assert bench.write(comm, 1, new_id) == 0
    assert bench.write(comm, 2, 5) == 0
    bench.start()
    for _ in range(20):
        bench.cycle()
    sent = [f.can_id for f in bench.frames]
    assert sent.count(new_id) == 4 and sent.count(old_id) == 0


def test_rod_force_limit_0x2011_and_tare_0x2012():
    bench = Bench()
    assert bench.write(0x2012, 0, 500) == 0
    reading = bench.read(0x2010)
    assert bench.write(0x2012, 0, 0) == 0
    assert bench.read(0x2010) - reading == pytest.approx(500, abs=30)  # 50 N, noise 0.5 N
    assert bench.write(0x2011, 0, 100) == 0  # 10 N
    _running(bench, 1500, 20)
    assert emcy.ROD_FORCE_LIMIT in bench.emcy_codes()


def test_the_only_mode_and_halt_option_are_accepted_as_they_are():
    bench = Bench()
    assert bench.write(0x6060, 0, S.MODE_CYCLIC_SYNC_TORQUE) == 0
    assert bench.write(0x605D, 0, 1) == 0
    assert bench.write(0x605D, 0, 2) == HIGH
    assert bench.read(0x6061) == S.MODE_CYCLIC_SYNC_TORQUE
