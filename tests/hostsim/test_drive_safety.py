"""The emulated drive's own safety behaviour: leaving NMT OPERATIONAL while enabled, limit
checks on the drive's own clock (no SYNC needed), a quick stop that completes without SYNC."""

import numpy as np
import pytest

from hostsim.drive import power_stage
from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.independent import IndependentRodPlant
from hostsim.plant.params import RodLoadParams, RodParams
from protocol import cia402, emcy, ids, nmt, objects, pdo, units
from protocol.frame import Frame

S = cia402


class Bench:
    """One drive on a bench: RPDOs and SYNCs by hand, 2 ms apart; the drive's own timers
    run between them when `idle` is called."""

    def __init__(self, od=None, plant=None, config=None):
        self.plant = plant or IndependentRodPlant()
        self.drive = Cia402Drive(
            1, 0, self.plant, np.random.default_rng(0), config or DriveConfig(od_overrides=od or {})
        )
        self.t = self.drive.config.boot_time_us
        self.frames = []
        self.frames += self.drive.step(self.t)
        self.drive.receive(nmt.command_frame(nmt.CMD_START), self.t)

    def cycle(self, controlword=None, torque=0):
        if controlword is not None:
            self.drive.receive(pdo.pack_rpdo1(1, controlword, torque), self.t + 1000)
        self.idle(self.t + 2000)
        self.drive.receive(Frame(ids.SYNC), self.t)
        self.frames += self.drive.step(self.t)

    def idle(self, until_us):
        """No frames arrive until until_us: run every timer of the drive up to it."""
        while True:
            due = self.drive.next_step_us()
            if due is None or due > until_us:
                break
            self.t = max(self.t, due)
            self.frames += self.drive.step(self.t)
        self.t = until_us
        self.plant.advance_to(until_us)

    def enable(self, torque=0, cycles=0):
        for cw in (0x06, 0x07, 0x0F):
            self.cycle(cw)
        for _ in range(cycles):
            self.cycle(0x0F, torque)
        assert self.drive.cia402_state == S.OPERATION_ENABLED
        return self

    def emcy_codes(self):
        return [emcy.parse_emcy(f)[0] for f in self.frames if f.can_id == ids.emcy_id(1)]


@pytest.mark.parametrize("command", [nmt.CMD_STOP, nmt.CMD_ENTER_PRE_OPERATIONAL])
def test_leaving_operational_while_enabled_quick_stops_and_says_so(command):
    bench = Bench().enable(1500, 40)
    assert bench.plant.motor_speed_rad_s(0) > 50  # moving at about 1.5 x rated torque
    t_stop = bench.t
    bench.drive.receive(Frame(ids.NMT, bytes((command, 0))), t_stop)  # 000#0200 / 000#8000
    bench.frames += bench.drive.step(t_stop)
    assert emcy.COMMUNICATION in bench.emcy_codes()  # told at once
    assert bench.drive.cia402_state == S.QUICK_STOP_ACTIVE  # 0x6007 = 3
    # no SYNC from now on: the drive brakes on its own clock and holds at rest (0x605A = 6)
    bench.idle(t_stop + 500_000)
    assert bench.drive.cia402_state == S.QUICK_STOP_ACTIVE
    assert bench.drive.stage.mode == power_stage.BRAKE
    assert abs(bench.plant.motor_speed_rad_s(0)) < bench.drive.config.standstill_rad_s


@pytest.mark.parametrize(
    "option, state, stage",
    [
        (cia402.QUICK_STOP_RAMP_STAY, S.QUICK_STOP_ACTIVE, power_stage.BRAKE),
        (cia402.QUICK_STOP_RAMP_THEN_DISABLE, S.SWITCH_ON_DISABLED, power_stage.OFF),
    ],
    ids=["ramp-and-hold", "ramp-then-disable"],
)
def test_quick_stop_completes_without_sync(option, state, stage):
    bench = Bench(od={(0x605A, 0): option}).enable(1500, 40)
    bench.cycle(0x02)  # quick stop, applied at this SYNC; then the controller falls silent
    assert bench.drive.cia402_state == S.QUICK_STOP_ACTIVE
    bench.idle(bench.t + 500_000)
    assert abs(bench.plant.motor_speed_rad_s(0)) < bench.drive.config.standstill_rad_s
    assert bench.drive.cia402_state == state
    assert bench.drive.stage.mode == stage


# -- frames from unexpected sources ------------------------------------------------------------
def _operational_bench():
    bench = Bench(od={(0x1016, 1): (0x10 << 16) | 250}).enable()
    bench.drive.receive(nmt.heartbeat_frame(0x10, nmt.STATE_OPERATIONAL), bench.t)
    return bench


UNEXPECTED = [
    (Frame(ids.NMT, b"\x01"), "nmt"),  # too short
    (Frame(ids.NMT, b"\x02\x00\x00"), "nmt"),  # too long: not a stop
    (Frame(ids.NMT, b"\x03\x00"), "nmt"),  # no such command
    (Frame(ids.NMT, b"\x02\x80"), "nmt"),  # node 128
    (Frame(ids.SYNC, b"\x05"), "sync"),  # a counter, but 0x1019 = 0
    (Frame(ids.sdo_rx_id(1), bytes.fromhex("e017100000000000")), "sdo"),
    (Frame(ids.sdo_rx_id(1), bytes.fromhex("4017")), "sdo"),
    (Frame(ids.rpdo1_id(1), b"\x0f\x00\xff"), "rpdo_length"),
    (Frame(ids.heartbeat_id(0x10), b"\x05\x00"), "heartbeat"),
    (Frame(ids.heartbeat_id(0x10), b"\x33"), "heartbeat"),  # no such state
    (Frame(ids.tpdo1_id(1), bytes(8)), "own_identifier"),  # another node speaks as drive 1
    (Frame(ids.emcy_id(1), bytes(8)), "own_identifier"),
    (Frame(ids.heartbeat_id(1), b"\x05"), "own_identifier"),
    (Frame(ids.sdo_tx_id(1), bytes(8)), "own_identifier"),
    (Frame(ids.rpdo1_id(1), b"\x0f\x00\x00\x00", is_remote=True), "not_classic"),
    (Frame(ids.NMT, b"\x02\x00", is_extended=True), "not_classic"),
    (Frame(ids.NMT, b"\x02\x00", is_fd=True), "not_classic"),
]


@pytest.mark.parametrize("frame, reason", UNEXPECTED, ids=[repr(f) for f, _r in UNEXPECTED])
def test_unexpected_frames_are_ignored_and_counted_by_reason(frame, reason):
    bench = _operational_bench()
    before = dict(bench.drive.rejected_by_reason)
    bench.drive.receive(frame, bench.t)
    bench.frames += bench.drive.step(bench.t)
    bench.cycle(0x0F, 300)
    tele = bench.drive.telemetry()
    assert tele["rejected_by_reason"].get(reason, 0) == before.get(reason, 0) + 1
    assert tele["rejected_frames"] == sum(tele["rejected_by_reason"].values())
    assert tele["nmt_state"] == "operational"  # and nothing else happened
    assert tele["cia402_state"] == "OPERATION ENABLED"
    assert emcy.PDO_LENGTH_ERROR in bench.emcy_codes() or not bench.emcy_codes()


def test_ordinary_traffic_for_other_nodes_is_not_counted():
    bench = _operational_bench()
    for frame in (
        nmt.command_frame(nmt.CMD_STOP, 2),  # another drive's NMT
        Frame(ids.tpdo1_id(2), bytes(8)),
        Frame(ids.rpdo1_id(3), bytes(4)),
        nmt.heartbeat_frame(4, nmt.STATE_OPERATIONAL),  # not this drive's consumer
        Frame(ids.emcy_id(0x10), bytes(8)),
        Frame(ids.sdo_rx_id(2), bytes(8)),
    ):
        bench.drive.receive(frame, bench.t)
    bench.cycle(0x0F, 300)
    assert bench.drive.telemetry()["rejected_by_reason"] == {}


def test_rpdo_and_sdo_outside_their_nmt_states_are_counted():
    bench = Bench()
    bench.drive.receive(nmt.command_frame(nmt.CMD_ENTER_PRE_OPERATIONAL), bench.t)
    bench.drive.receive(pdo.pack_rpdo1(1, 0x06, 0), bench.t)
    bench.drive.receive(nmt.command_frame(nmt.CMD_STOP), bench.t)
    bench.drive.receive(Frame(ids.sdo_rx_id(1), bytes.fromhex("4000100000000000")), bench.t)
    assert bench.drive.step(bench.t) == []  # no SDO answer in STOPPED
    assert bench.drive.rejected_by_reason == {"rpdo_not_operational": 1, "sdo_while_stopped": 1}


# -- limit checks on the drive's own clock -------------------------------------------------------
def _slow_sync_bench(od):
    """SYNC every 20 ms (0x1006), so that a check at SYNC only would come up to 20 ms late."""
    od = {(0x1006, 0): 20_000, (0x1400, 5): 100, **od}
    bench = Bench(od=od)
    for cw in (0x06, 0x07, 0x0F):
        bench.drive.receive(pdo.pack_rpdo1(1, cw, 0), bench.t + 1000)
        bench.idle(bench.t + 20_000)
        bench.drive.receive(Frame(ids.SYNC), bench.t)
        bench.frames += bench.drive.step(bench.t)
    assert bench.drive.cia402_state == S.OPERATION_ENABLED
    return bench


@pytest.mark.parametrize(
    "od, code",
    [
        ({(0x2011, 0): 300}, emcy.ROD_FORCE_LIMIT),  # 30 N: the load's inertia alone
        ({(0x607D, 2): 876_000}, emcy.POSITION_LIMIT),  # 271.94 mm: 0.4 mm ahead of the rod
    ],
)
def test_limit_checks_run_between_syncs(od, code):
    bench = _slow_sync_bench(od)
    bench.drive.receive(pdo.pack_rpdo1(1, 0x0F, 3000), bench.t + 1000)
    bench.idle(bench.t + 20_000)
    t_apply = bench.t
    bench.drive.receive(Frame(ids.SYNC), t_apply)  # full torque from this SYNC on
    bench.frames += bench.drive.step(t_apply)
    bench.idle(t_apply + 19_000)  # the next SYNC is 20 ms away
    found = [t for t, c in bench.drive.emcy_sent if c == code]
    # found by one of the drive's own checks, every limit_check_us after the SYNC, long
    # before the next SYNC
    assert found and t_apply < found[0] <= t_apply + 10_000
    assert (found[0] - t_apply) % bench.drive.config.limit_check_us == 0


# -- software position limits leave the stopping distance --------------------------------------
LIGHT = RodLoadParams(mass_kg=0.0, damping_N_s_per_m=0.0)  # a rod off the wearer: fastest


@pytest.mark.parametrize("load", [LIGHT, RodLoadParams()], ids=["no load", "trunk"])
@pytest.mark.parametrize("torque", [3000, -3000], ids=["extending", "retracting"])
def test_a_rod_at_full_speed_stops_inside_the_limits(load, torque):
    """A runaway (full torque commanded every cycle) from mid-stroke: the drive's braking-
    distance aware check stops it inside 0x607D, short of the mechanical ends."""
    bench = Bench(plant=IndependentRodPlant(RodParams(load=load))).enable()
    top_speed = 0.0
    for _ in range(1000):
        bench.cycle(0x0F, torque)
        top_speed = max(top_speed, abs(bench.plant.motor_speed_rad_s(0)))
    assert emcy.POSITION_LIMIT in bench.emcy_codes()
    assert bench.drive.cia402_state == S.FAULT
    assert abs(bench.plant.motor_speed_rad_s(0)) < 1e-3
    m_per_rad = 0.002 / (2 * np.pi)
    assert top_speed * m_per_rad > (0.25 if load is LIGHT else 0.15)  # near the motor's top
    truth = bench.plant.truth(0)
    low_mm = units.inc_to_rod_length_um(objects.POSITION_LIMIT_MIN_INC) / 1000
    high_mm = units.inc_to_rod_length_um(objects.POSITION_LIMIT_MAX_INC) / 1000
    assert low_mm < truth["min_length_mm"] and truth["max_length_mm"] < high_mm
    assert low_mm > units.ROD_MIN_LENGTH_UM / 1000 and high_mm < units.ROD_MAX_LENGTH_UM / 1000
