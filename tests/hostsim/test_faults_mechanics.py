"""Each fault kind does what docs/faults.md says, seen on the bus, in the nodes and in the
plant of short lockstep runs (rod-exercise: the rods move, RUN from 40 ms on)."""

import math
import re

import pytest

from hostsim.bus import ERROR_FRAME_BITS, RECOVERY_BITS, LockstepBus
from hostsim.drive import power_stage
from hostsim.drive.power_stage import PowerStage
from hostsim.faults.kinds import KINDS
from hostsim.plant.coupled import CoupledPlant
from hostsim.plant.independent import IndependentRodPlant
from hostsim.plant.params import MotorParams, PowerStageParams
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import SCENARIOS
from protocol import ids, nmt, pdo
from protocol.busload import INTERMISSION_BITS
from protocol.frame import Frame

T0 = 300_000  # injection time of these tests (us): the rods are moving
END = 340_000


def _runner(*specs, duration_s=0.36, plant="coupled"):
    runner = LockstepRunner(
        SCENARIOS["rod-exercise"](),
        RunConfig(duration_s=duration_s, faults=specs, plant=plant),
    )
    frames = []
    runner.add_listener(lambda frame, t, sender: frames.append((t, frame, sender)))
    return runner, frames


def _port(runner, node):
    for p in runner.ports:
        if (node == "controller" and p.node is runner.controller) or (
            getattr(p.node, "node_id", None) == node and p.node is not runner.controller
        ):
            return p.port
    raise KeyError(node)


def _ids(frames, lo, hi):
    return [f.can_id for t, f, _ in frames if lo <= t < hi]


def test_every_kind_has_an_injection():
    """The injector knows every kind of the table (an unknown one would fail at its start)."""
    specs = [re.sub(r"@[0-9.]+s", "@50ms", KINDS[name].example) for name in KINDS]
    runner, _ = _runner(*specs, duration_s=0.06)
    runner.run_until(60_000)
    assert all(o.t_inject_us == 50_000 for o in runner.faults.outcomes)


def test_drop_by_id_removes_exactly_those_frames_for_the_duration():
    runner, frames = _runner("drop:0x182@300ms+20ms")
    runner.run_until(END)
    assert 0x182 not in _ids(frames, T0 + 500, T0 + 20_000)
    assert 0x181 in _ids(frames, T0 + 500, T0 + 20_000)
    assert 0x182 in _ids(frames, T0 - 4000, T0) and 0x182 in _ids(frames, T0 + 20_500, END)


def test_drop_by_node_silences_that_sender_only():
    runner, frames = _runner("drop:3@300ms+20ms")
    runner.run_until(END)
    port = _port(runner, 3)
    during = [s for t, _f, s in frames if T0 + 500 <= t < T0 + 20_000]
    assert port not in during and len(during) > 20
    assert port in [s for t, _f, s in frames if t >= T0 + 20_500]


def test_a_probability_drops_some_frames_from_the_seeded_stream():
    runner, frames = _runner("drop:0x182@300ms+40ms:0.5")
    runner.run_until(END)
    n = _ids(frames, T0 + 500, T0 + 40_000).count(0x182)
    assert 3 <= n <= 17  # of 20, each kept with probability 0.5


def test_delay_holds_frames_back_by_the_value():
    runner, frames = _runner("delay:0x182@300ms+20ms:10ms")
    runner.run_until(END)
    # the last frame queued before T0 arrives at once; the next ones only 10 ms after T0
    assert 0x182 not in _ids(frames, T0 + 500, T0 + 10_000)
    assert 0x182 in _ids(frames, T0 + 10_000, T0 + 12_500)  # next SYNC within 2 ms


def test_duplicate_sends_every_matching_frame_twice():
    runner, frames = _runner("duplicate:0x201@300ms+20ms")
    runner.run_until(END)
    assert _ids(frames, T0 - 20_000, T0).count(0x201) == 10
    assert _ids(frames, T0 + 2000, T0 + 18_000).count(0x201) == 16


def test_corrupt_frames_reach_nobody_count_errors_and_take_the_sender_bus_off():
    runner, frames = _runner("corrupt:0x182@300ms+20ms")
    runner.run_until(END)
    stats = runner.bus.stats
    assert 0x182 not in _ids(frames, T0 + 500, T0 + 20_000)
    assert stats.corrupted_frames == stats.error_frames >= 32
    # 32 failed attempts in a row: TEC 256, bus off (and back after the recovery time)
    assert stats.bus_off_events >= 1
    assert 0x182 in _ids(frames, T0 + 20_000, END)


def test_error_frames_occupy_the_bus_for_their_duration():
    runner, frames = _runner("error-frames@300ms+5ms")
    runner.run_until(T0 + 4999)
    # every node counted each error frame: error passive, not bus off (REC never is)
    assert all(state == "error-passive" for state in map(runner.bus.error_state, range(5)))
    runner.run_until(END)
    assert _ids(frames, T0 + 1, T0 + 5000) == []
    frame_us = ERROR_FRAME_BITS + INTERMISSION_BITS  # at 1 Mbit/s
    assert runner.bus.stats.error_frames == math.ceil(5000 / frame_us)
    assert len(_ids(frames, T0 + 5000, T0 + 7000)) > 5
    assert max(runner.bus.rec) < math.ceil(5000 / frame_us)  # frames received count it down


def test_bus_off_silences_a_node_and_it_rejoins_after_the_recovery_bits():
    runner, frames = _runner("bus-off:2@300ms+20ms")
    port = _port(runner, 2)
    drive = runner.drives[1]
    runner.run_until(T0 + 1)
    syncs = drive.sync_count
    runner.run_until(T0 + 20_000)
    assert drive.sync_count == syncs  # it hears nothing either
    runner.run_until(END)
    recovery_us = 1408  # 128 x 11 recessive bits at 1 Mbit/s
    assert runner.bus.bits_to_us(RECOVERY_BITS) == recovery_us
    sent = [t for t, _f, s in frames if s == port and t > T0 + 300]  # past the one on the bus
    assert sent and sent[0] >= T0 + 20_000 + recovery_us
    assert runner.bus.error_state(port) == "error-active"


def test_bus_off_without_duration_lasts():
    runner, frames = _runner("bus-off:2@300ms")
    runner.run_until(END)
    assert not [t for t, _f, s in frames if s == _port(runner, 2) and t > T0 + 200]
    assert runner.bus.error_state(_port(runner, 2)) == "bus-off"


def test_power_loss_silences_the_drive_opens_its_bridge_and_it_reboots():
    runner, frames = _runner("power-loss:2@300ms+10ms", duration_s=0.4)
    drive = runner.drives[1]
    runner.run_until(T0 + 1)
    assert drive.stage.mode == power_stage.OFF
    runner.run_until(T0 + 10_000)
    assert not [t for t, _f, s in frames if s == _port(runner, 2) and t > T0 + 200]
    runner.run_until(400_000)
    boot = [
        t
        for t, f, _s in frames
        if f.can_id == ids.heartbeat_id(2) and t > T0 and f.data[0] == nmt.STATE_BOOTUP
    ]
    assert boot and boot[0] >= T0 + 10_000 + drive.config.boot_time_us
    assert drive.telemetry()["nmt_state"] != "initialising"


def _positions(frames, cob_id, lo, hi):
    return [pdo.unpack_tpdo1(f)[1] for t, f, _ in frames if f.can_id == cob_id and lo <= t < hi]


def test_encoder_freeze_repeats_the_last_position_while_the_rod_moves():
    runner, frames = _runner("encoder-freeze:3@300ms+20ms")
    runner.run_until(END)
    frozen = _positions(frames, 0x183, T0 + 500, T0 + 20_000)
    assert len(frozen) >= 8 and len(set(frozen)) == 1
    assert len(set(_positions(frames, 0x183, T0 - 20_000, T0))) > 5
    assert len(set(_positions(frames, 0x183, T0 + 20_500, END))) > 5


def test_encoder_jump_adds_its_length_in_increments():
    runner, frames = _runner("encoder-jump:2@300ms:5mm")
    runner.run_until(T0 + 5000)
    before = _positions(frames, 0x182, T0 - 2500, T0)[-1]
    after = _positions(frames, 0x182, T0 + 500, T0 + 2500)[0]
    jump_inc = 5000 * 1024 // 125  # 5 mm at 125/1024 um per increment
    assert abs(after - before - jump_inc) < 200  # the rod itself moves < 0.1 mm per cycle


def test_loadcell_offset_and_stuck():
    runner, frames = _runner("loadcell-offset:1@300ms:100N", "loadcell-stuck:4@300ms")
    runner.run_until(T0 + 10_000)
    cell1 = runner.drives[0].load_cell
    assert cell1.fault(123, cell1) == 123 + 1000  # 100 N in 0.1 N
    stuck = [pdo.unpack_tpdo1(f)[2] for t, f, _ in frames if f.can_id == 0x184 and t > T0 + 500]
    assert len(stuck) >= 3 and len(set(stuck)) == 1


def test_runaway_flips_the_current_against_the_reference():
    stage = PowerStage(PowerStageParams(), MotorParams())
    stage.command_torque(0.05)
    for _ in range(20):
        stage.step(0.0, 1e-4)
    assert stage.current_A > 0
    stage.polarity = -1
    for _ in range(20):
        stage.step(0.0, 1e-4)
    assert stage.current_A == pytest.approx(-stage.current_ref_A, rel=1e-3)
    runner, _ = _runner("runaway:1@300ms")
    runner.run_until(T0 + 3000)
    assert runner.drives[0].stage.polarity == -1


def test_push_changes_the_rod_force_at_once_in_both_plants():
    for plant in ("coupled", "independent"):
        runner, _ = _runner("push:2@300ms+20ms:400N", plant=plant)
        runner.run_until(T0 - 1)
        runner.plant.advance_to(T0)
        before = runner.plant.rod_force_N(1)
        runner.run_until(T0)
        assert runner.plant.rod_force_N(1) == pytest.approx(before + 400.0, abs=1.0), plant
        runner.run_until(T0 + 20_000)
        assert runner.plant.actuators[1].external_N == 0.0


def test_the_external_push_loads_the_actuator():
    plant = IndependentRodPlant()
    plant.set_external_force(0, 300.0)
    plant.advance_to(20_000)
    assert plant.motor_speed_rad_s(0) < 0  # pushed in (compression positive)
    assert plant.motor_speed_rad_s(1) == 0.0


def test_a_trunk_push_turns_the_trunk_about_its_axis():
    plant = CoupledPlant()
    free = CoupledPlant()
    for act in plant.actuators + free.actuators:
        act.set_brake(False)
    plant.set_external_moment((0.0, 40.0, 0.0))
    plant.advance_to(50_000)
    free.advance_to(50_000)
    assert plant.angular_velocity_rad_s("world")[1] - free.angular_velocity_rad_s("world")[1] > 0.01
    with pytest.raises(ValueError, match="push-trunk needs a plant with a trunk"):
        _runner("push-trunk:y@300ms:40Nm", plant="independent")


def test_heartbeat_stop_removes_only_the_heartbeat():
    runner, frames = _runner("heartbeat-stop:4@300ms")
    runner.run_until(500_000)
    assert ids.heartbeat_id(4) not in _ids(frames, T0, 500_000)
    assert ids.heartbeat_id(3) in _ids(frames, T0, 500_000)
    assert 0x184 in _ids(frames, T0, T0 + 10_000)


def test_overrun_holds_the_controller_back_then_it_counts_overruns():
    runner, frames = _runner("overrun@300ms:5ms")
    runner.run_until(T0 + 4000)
    assert ids.SYNC not in _ids(frames, T0 + 500, T0 + 4000)
    runner.run_until(T0 + 8000)
    assert runner.controller.telemetry()["overruns"] >= 1


def test_controller_crash_stops_everything_it_sends():
    runner, frames = _runner("controller-crash@300ms")
    runner.run_until(END)
    port = _port(runner, "controller")
    assert not [t for t, _f, s in frames if s == port and t > T0 + 300]
    assert [t for t, _f, s in frames if s == port and T0 - 2000 < t < T0]


def test_sync_loss_drops_the_sync_only():
    runner, frames = _runner("sync-loss@300ms+10ms")
    runner.run_until(END)
    assert ids.SYNC not in _ids(frames, T0 + 100, T0 + 10_000)
    assert ids.SYNC in _ids(frames, T0 + 10_000, END)


def test_bus_corrupt_filter_unit():
    """The bus alone: a corrupted frame is on the bus, delivered to nobody, retransmitted."""
    bus = LockstepBus()
    a = bus.attach("a")
    bus.attach("b")
    attempts = []
    bus.corrupt_filter = lambda port, frame: (attempts.append(port), len(attempts) == 1)[1]
    bus.queue(a, Frame(0x123, b"\x01"))
    t = 0
    delivered = []
    for _ in range(10):
        bus.start_if_idle(t)
        t = bus.next_event_us()
        if t is None:
            break
        got = bus.deliver_due(t)
        if got is not None:
            delivered.append((t, got[1].can_id))
    assert len(attempts) == 2 and delivered and delivered[0][1] == 0x123
    assert bus.stats.corrupted_frames == 1 and bus.tec[a] == 7  # +8, then -1 for the success


def test_outcome_safe_time_is_after_the_last_unsafe_sample():
    from hostsim.faults import parse_spec
    from hostsim.faults.outcome import Outcome

    outcome = Outcome(parse_spec("runaway:1@1s"))
    truth = [{"min_length_mm": 200.0, "max_length_mm": 300.0, "peak_force_N": 10.0}] * 4
    outcome.injected(1000, truth)
    outcome.sample(1000, True, 0.0, 5.0)  # safe before detection: does not count
    outcome.detect(2000, "drive 1: x", 0x8700, None)
    for t, safe in ((2000, True), (3000, False), (4000, True), (5000, True)):
        outcome.sample(t, safe, 0.0, 5.0)
    assert outcome.as_dict()["t_safe_s"] == 0.004
    outcome.sample(6000, False, 1.5, 50.0)
    grown = [dict(truth[0], max_length_mm=334.0, peak_force_N=80.0)] + truth[1:]
    outcome.finish(grown, 167.0, 333.0)
    result = outcome.as_dict()
    assert result["t_safe_s"] is None
    assert result["max_overtravel_mm"] == 1.5  # the sample beats the grown extreme (1.0)
    assert result["max_force_N"] == 80.0  # the plant's exact peak beats the samples
