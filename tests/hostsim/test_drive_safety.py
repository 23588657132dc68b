"""The emulated drive's own safety behaviour: leaving NMT OPERATIONAL while enabled, limit
checks on the drive's own clock (no SYNC needed), a quick stop that completes without SYNC."""

import numpy as np
import pytest

from hostsim.drive import power_stage
from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.independent import IndependentRodPlant
from protocol import cia402, emcy, ids, nmt, pdo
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
    # no SYNC from now on: the drive brakes on its own clock and switches off at rest
    bench.idle(t_stop + 500_000)
    assert bench.drive.cia402_state == S.SWITCH_ON_DISABLED  # 0x605A = 2
    assert bench.drive.stage.mode == power_stage.OFF
    assert abs(bench.plant.motor_speed_rad_s(0)) < bench.drive.config.standstill_rad_s


def test_quick_stop_completes_without_sync():
    bench = Bench().enable(1500, 40)
    bench.cycle(0x02)  # quick stop, applied at this SYNC; then the controller falls silent
    assert bench.drive.cia402_state == S.QUICK_STOP_ACTIVE
    bench.idle(bench.t + 500_000)
    assert bench.drive.cia402_state == S.SWITCH_ON_DISABLED
    assert bench.drive.stage.mode == power_stage.OFF
