"""CiA 402 device control of the emulated drive: every transition, faults, resets."""

import numpy as np
import pytest

from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.independent import IndependentRodPlant
from hostsim.plant.params import RodLoadParams, RodParams
from protocol import cia402, emcy, ids, nmt, pdo
from protocol.frame import Frame

S = cia402
CW = {
    S.CMD_SHUTDOWN: 0x06,
    S.CMD_SWITCH_ON: 0x07,
    S.CMD_ENABLE_OPERATION: 0x0F,
    S.CMD_DISABLE_VOLTAGE: 0x00,
    S.CMD_QUICK_STOP: 0x02,
    S.CMD_FAULT_RESET: 0x80,
}


class Bench:
    """One drive on a bench: RPDOs and SYNCs by hand, 2 ms apart."""

    def __init__(self, plant=None, **overrides):
        self.plant = plant or IndependentRodPlant()
        od = {(0x605A, 0): overrides.pop("qs_option", 2)}
        od.update(overrides.pop("od", {}))
        self.drive = Cia402Drive(
            1, 0, self.plant, np.random.default_rng(0), DriveConfig(od_overrides=od, **overrides)
        )
        self.t = self.drive.config.boot_time_us
        self.drive.step(self.t)
        self.drive.receive(Frame(0, b"\x01\x00"), self.t)
        self.frames = []

    def cycle(self, controlword=None, torque=0):
        if controlword is not None:
            self.drive.receive(pdo.pack_rpdo1(1, controlword, torque), self.t + 1000)
        self.t += 2000
        self.drive.receive(Frame(ids.SYNC), self.t)
        out = self.drive.step(self.t)
        self.frames += out
        return out

    def emcy_codes(self):
        return [emcy.parse_emcy(f)[0] for f in self.frames if f.can_id == ids.emcy_id(1)]

    @property
    def state(self):
        tpdo = [f for f in self.frames if f.can_id == ids.tpdo1_id(1)][-1]
        return S.state_from_statusword(pdo.unpack_tpdo1(tpdo)[0])

    def go(self, state):
        """Bring the drive to a state by the standard path."""
        path = {
            S.SWITCH_ON_DISABLED: [],
            S.READY_TO_SWITCH_ON: [0x06],
            S.SWITCHED_ON: [0x06, 0x07],
            S.OPERATION_ENABLED: [0x06, 0x07, 0x0F],
            S.QUICK_STOP_ACTIVE: [0x06, 0x07, 0x0F, 0x02],
        }[state]
        self.cycle()
        for cw in path:
            self.cycle(cw)
        assert self.state == state
        return self


@pytest.mark.parametrize("key", sorted(S.TRANSITIONS))
def test_every_commanded_transition_of_the_table(key):
    state, command = key
    expected, number = S.TRANSITIONS[key]
    if state == S.FAULT:
        bench = Bench().go(S.OPERATION_ENABLED)
        bench.drive.inject_fault(emcy.GENERIC, bench.t)
        bench.drive.clear_fault(emcy.GENERIC)
        bench.cycle(0x0F)
        bench.cycle(0x0F)  # fault reaction: at rest, brakes to FAULT at once
        assert bench.state == S.FAULT
        bench.cycle(0x00)  # bit 7 low first, so that the next word is a rising edge
    else:
        # "stay" quick-stop option so that QUICK STOP ACTIVE can be commanded out of
        bench = Bench(qs_option=6).go(state)
    bench.cycle(CW[command])
    assert bench.state == expected, f"transition {number}"


def test_quick_stop_with_option_2_brakes_then_switches_off():
    bench = Bench().go(S.OPERATION_ENABLED)
    for _ in range(25):  # 50 ms at 1.5 x rated torque: about 0.15 m/s, 4 mm of travel
        bench.cycle(0x0F, 1500)
    assert abs(bench.plant.motor_speed_rad_s(0)) > 50
    bench.cycle(0x02)
    assert bench.state == S.QUICK_STOP_ACTIVE
    states = [
        S.state_from_statusword(pdo.unpack_tpdo1(f)[0])
        for _ in range(300)
        for f in bench.cycle(0x02)
        if f.can_id == ids.tpdo1_id(1)
    ]
    assert states[-1] == S.SWITCH_ON_DISABLED
    assert abs(bench.plant.motor_speed_rad_s(0)) < 2.0


def test_fault_latches_and_reset_is_refused_while_the_cause_persists():
    bench = Bench().go(S.OPERATION_ENABLED)
    bench.drive.inject_fault(emcy.ENCODER_FAULT, bench.t)
    bench.frames += bench.drive.step(bench.t)
    assert emcy.ENCODER_FAULT in bench.emcy_codes()
    bench.cycle(0x0F)
    assert bench.state == S.FAULT  # encoder faults switch off at once, no braking
    assert bench.drive.stage.mode == 0
    bench.cycle(0x00)
    bench.cycle(0x80)  # reset while the encoder is still broken
    assert bench.state == S.FAULT
    assert bench.emcy_codes().count(emcy.ENCODER_FAULT) == 2
    bench.drive.clear_fault(emcy.ENCODER_FAULT)
    bench.cycle(0x00)
    bench.cycle(0x80)
    assert bench.state == S.SWITCH_ON_DISABLED
    assert bench.emcy_codes()[-1] == emcy.NO_ERROR
    assert bench.drive.od.get(0x1001) == 0


def test_emcy_carries_code_error_register_and_state():
    bench = Bench().go(S.OPERATION_ENABLED)
    bench.drive.inject_fault(emcy.OVER_CURRENT, bench.t)
    frame = [f for f in bench.drive.step(bench.t) if f.can_id == ids.emcy_id(1)][0]
    code, register, extra = emcy.parse_emcy(frame)
    assert code == emcy.OVER_CURRENT
    assert register & emcy.ERR_REG_GENERIC and register & emcy.ERR_REG_CURRENT
    assert extra[0] == S.FAULT_REACTION_ACTIVE


def test_heartbeat_consumer_timeout_quick_stops():
    bench = Bench(od={(0x1016, 1): (0x10 << 16) | 50})
    bench.go(S.OPERATION_ENABLED)
    t_heartbeat = bench.t
    bench.drive.receive(nmt.heartbeat_frame(0x10, nmt.STATE_OPERATIONAL), t_heartbeat)
    assert bench.drive._consumer_deadline_us() == t_heartbeat + 50_000 + 1
    first_error_t = None
    while bench.t < t_heartbeat + 70_000:
        bench.cycle(0x0F)
        if first_error_t is None and emcy.HEARTBEAT_ERROR in bench.emcy_codes():
            first_error_t = bench.t
    # detected at the first SYNC after the deadline, and the drive stops
    assert t_heartbeat + 50_000 < first_error_t <= t_heartbeat + 52_000
    assert bench.state in (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED)


def test_sync_loss_is_a_communication_error():
    bench = Bench().go(S.OPERATION_ENABLED)
    t_sync = bench.t
    # the drive wakes on its own clock between SYNCs (its limit checks, silently) and
    # reports the SYNC loss just after 3 x 0x1006
    while True:
        due = bench.drive.next_step_us()
        out = bench.drive.step(due)
        if out:
            break
        assert due < t_sync + 3 * 2000 + 1
    assert due == t_sync + 3 * 2000 + 1
    codes = [emcy.parse_emcy(f)[0] for f in out if f.can_id == ids.emcy_id(1)]
    assert codes == [emcy.SYNC_ERROR]
    assert bench.drive.cia402_state in (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED)


@pytest.mark.parametrize("ttype, expected", [(1, 20), (4, 5), (10, 2)])
def test_tpdo_transmission_type_every_nth_sync(ttype, expected):
    bench = Bench(od={(0x1800, 2): ttype})
    for _ in range(20):
        bench.cycle()
    assert sum(f.can_id == ids.tpdo1_id(1) for f in bench.frames) == expected


def test_disabled_tpdo_is_not_sent():
    bench = Bench(od={(0x1801, 1): 0x80000281})
    for _ in range(20):
        bench.cycle()
    assert not any(f.can_id == ids.tpdo2_id(1) for f in bench.frames)


def test_quick_stop_decelerates_at_0x6085():
    # a rod with half the trunk's equivalent mass and damping: the drive's 5.22 A can
    # follow a 1.5 m/s^2 ramp there (with the whole trunk it brakes at about 1.2 m/s^2)
    load = RodLoadParams(mass_kg=RodLoadParams.mass_kg / 2, damping_N_s_per_m=2000.0)
    decel = 1.5  # m/s^2 at the rod
    bench = Bench(
        plant=IndependentRodPlant(RodParams(load=load)),
        od={(0x6085, 0): round(decel / (0.002 / 16384))},
    ).go(S.OPERATION_ENABLED)
    for _ in range(100):
        bench.cycle(0x0F, 2000)
    m_per_rad = 0.002 / (2 * np.pi)
    v0 = bench.plant.motor_speed_rad_s(0) * m_per_rad
    assert v0 > 0.05
    bench.cycle(0x02)
    speeds = []
    while len(speeds) * 0.002 < 0.6 * v0 / decel:
        bench.cycle(0x02)
        speeds.append(bench.plant.motor_speed_rad_s(0) * m_per_rad)
    # the speed follows the ramp: the slope over the middle of the stop is the deceleration
    k0, k1 = len(speeds) // 3, len(speeds) - 1
    slope = (speeds[k0] - speeds[k1]) / ((k1 - k0) * 0.002)
    assert slope == pytest.approx(decel, rel=0.15)


def test_halt_brakes_holds_and_resumes_in_operation_enabled():
    bench = Bench().go(S.OPERATION_ENABLED)
    for _ in range(50):
        bench.cycle(0x0F, 1500)
    assert bench.plant.motor_speed_rad_s(0) > 20
    for _ in range(150):
        bench.cycle(0x0F | S.CW_HALT, 1500)  # torque target ignored while halted
    tpdo = [f for f in bench.frames if f.can_id == ids.tpdo1_id(1)][-1]
    sw = pdo.unpack_tpdo1(tpdo)[0]
    assert S.state_from_statusword(sw) == S.OPERATION_ENABLED
    assert sw & S.SW_TARGET_REACHED
    assert abs(bench.plant.motor_speed_rad_s(0)) < 2.0
    for _ in range(20):
        bench.cycle(0x0F, 1500)
    assert bench.plant.motor_speed_rad_s(0) > 5  # torque applies again
