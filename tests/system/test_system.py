"""build_system, named random streams, probes, overruns and the posture error of a run."""

import numpy as np
from scipy.spatial.transform import Rotation

from firmware.supervisor import STOP_LOST_FEEDBACK
from hostsim.rigid_body import rotation_angles
from hostsim.runner import LockstepRunner
from hostsim.scenario import lumbar, nominal
from hostsim.system import RandomStreams, RunConfig, build_system
from protocol import cia402, emcy, ids


def test_named_streams_are_independent_of_each_other():
    a = RandomStreams(5).rng("drive1.response").integers(0, 1 << 30, 8)
    streams = RandomStreams(5)
    streams.rng("drive2.response").integers(0, 1 << 30, 1000)  # another stream drawn from
    b = streams.rng("drive1.response").integers(0, 1 << 30, 8)
    c = RandomStreams(6).rng("drive1.response").integers(0, 1 << 30, 8)
    d = RandomStreams(5).rng("drive1.sensors").integers(0, 1 << 30, 8)
    assert list(a) == list(b)
    assert list(a) != list(c) and list(a) != list(d)


def test_build_system_makes_the_default_system():
    system = build_system(RunConfig(), lumbar())
    assert type(system.plant).__name__ == "CoupledPlant"
    assert [s.kind for s in system.slots] == ["firmware"] + ["drives"] * 4
    assert system.slots[0].node is system.controller
    assert [d.node_id for d in system.drives] == list(ids.DRIVE_NODE_IDS)
    assert len(system.friction_drifts) == 4  # LuGre with drift on every shaft


def test_rotation_angle_between_postures_matches_scipy():
    rng = np.random.default_rng(1)
    a = rng.uniform(-1.2, 1.2, (200, 3))
    b = a + rng.normal(0, 0.2, (200, 3))

    def rot(p):  # R = Rz(alpha) Ry(beta) Rx(gamma)
        return Rotation.from_euler("ZYX", p)

    want = (rot(a).inv() * rot(b)).magnitude()
    assert np.allclose(rotation_angles(a, b), want, atol=1e-9)
    assert np.allclose(rotation_angles(a, a), 0.0, atol=1e-7)


class _CycleProbe:
    def __init__(self):
        self.frames = 0
        self.cycles = []

    def on_frame(self, frame, now_us, sender):
        self.frames += 1

    def on_control(self, node):
        self.cycles.append((node.cycle_index(), node.tracking()))


def test_probes_see_every_frame_and_every_control_cycle():
    runner = LockstepRunner(nominal(), RunConfig(duration_s=0.5, plant="independent"))
    probe = _CycleProbe()
    runner.add_probe(probe)
    out = runner.run().as_dict()
    assert probe.frames == out["bus"]["frames"]
    cycles = [c for c, _ in probe.cycles]
    assert cycles == list(range(cycles[0], cycles[0] + len(cycles)))  # one per SYNC, in order
    assert len(cycles) == out["controller"]["cycles"]
    assert any(t for _, t in probe.cycles)


def test_a_late_step_counts_an_overrun_and_skips_that_cycle(running_runner):
    runner = running_runner(nominal(), RunConfig(duration_s=1.0, plant="independent"))
    ctrl = runner.controller
    assert ctrl.telemetry()["phase"] == "RUN" and ctrl.overruns == 0
    t_sync = ctrl.next_sync_us
    assert ctrl.step(t_sync)[0].can_id == ids.SYNC  # control now pending
    cycles = ctrl.cycles_run
    frames = ctrl.step(t_sync + ctrl.config.cycle_us)  # the deadline passed unserved
    assert ctrl.overruns == 1
    # the late cycle's control is not run late: the next SYNC goes out, its control waits
    # for its own TPDO1s or its deadline
    assert [f.can_id for f in frames] == [ids.SYNC]
    assert ctrl.cycles_run == cycles
    assert ctrl.telemetry()["overruns"] == 1


def test_posture_error_is_reported_for_the_coupled_plant_only():
    coupled = LockstepRunner(lumbar(), RunConfig(duration_s=2.0)).run().as_dict()
    err = coupled["platform"]["posture_error_deg"]
    assert 0.0 < err["rms"] <= err["max"] < 5.0
    independent = LockstepRunner(lumbar(), RunConfig(duration_s=0.5, plant="independent"))
    assert independent.run().as_dict()["platform"] is None


def test_a_drive_that_falls_silent_is_stopped_within_the_stale_limit(running_runner):
    runner = running_runner(nominal(), RunConfig(duration_s=1.0, plant="independent"))
    ctrl = runner.controller
    sent = []
    runner.add_listener(lambda frame, now_us, sender: sent.append((now_us, frame)))
    drive = runner.drives[2]
    silent_from = runner.now_us
    drive.step = lambda now_us: []  # drive 3 answers nothing from now on (frozen firmware)
    drive.next_step_us = lambda: None  # and its timers (its own limit checks) never fire
    runner.run_until(silent_from + 20_000)
    assert ctrl.telemetry()["phase"] == "STOPPED"
    assert ctrl.supervisor.stop_code == STOP_LOST_FEEDBACK and ctrl.supervisor.stop_rod == 2
    stop_emcy = [
        (t, f) for t, f in sent if f.can_id == ids.emcy_id(ctrl.node_id) and f.data[:2] != b"\0\0"
    ]
    assert len(stop_emcy) == 1
    t_emcy, frame = stop_emcy[0]
    assert emcy.parse_emcy(frame)[0] == emcy.SUP_LOST_COMMUNICATION
    # three stale cycles, then the stop goes out with the next RPDOs: within 4 cycles
    assert t_emcy - silent_from <= 4 * ctrl.config.cycle_us + 1000
    quick_stops = {
        f.can_id
        for t, f in sent
        if t >= t_emcy and f.can_id in {ids.rpdo1_id(n) for n in (1, 2, 4)}
    }
    assert quick_stops == {ids.rpdo1_id(n) for n in (1, 2, 4)}
    # category 1: quick stop until rod 1 is seen at rest, then disable voltage, torque 0
    words = [
        int.from_bytes(f.data[:2], "little")
        for t, f in sent
        if t >= t_emcy and f.can_id == ids.rpdo1_id(1)
    ]
    torques = {f.data[2:4] for t, f in sent if t >= t_emcy and f.can_id == ids.rpdo1_id(1)}
    assert torques == {b"\0\0"}
    n_quick = words.index(cia402.CONTROLWORD_DISABLE_VOLTAGE)
    assert n_quick >= 1
    assert set(words[:n_quick]) == {cia402.CONTROLWORD_QUICK_STOP}
    assert set(words[n_quick:]) == {cia402.CONTROLWORD_DISABLE_VOLTAGE}


def test_one_overrun_is_tolerated_two_in_a_row_stop_with_an_emcy(running_runner):
    cycle = RunConfig().cycle_us
    for late_syncs, stops in ((1, False), (2, True)):
        runner = running_runner(nominal(), RunConfig(duration_s=1.0, plant="independent"))
        ctrl = runner.controller
        t = ctrl.next_sync_us
        for k in range(late_syncs + 1):  # each step a whole cycle late: control never ran
            ctrl.step(t + k * cycle)
        # then the host catches up: the pending cycle's control runs on its deadline
        sent = []
        runner.add_listener(lambda frame, now_us, sender, sent=sent: sent.append(frame))
        runner.run_until(t + (late_syncs + 3) * cycle)
        assert ctrl.overruns == late_syncs
        assert (ctrl.telemetry()["phase"] == "STOPPED") == stops
        emcys = [emcy.parse_emcy(f)[0] for f in sent if f.can_id == ids.emcy_id(ctrl.node_id)]
        assert emcys == ([emcy.SUP_STEP_OVERRUN] if stops else [])


def test_the_supervisor_corrects_sag_with_the_plants_own_straps():
    import dataclasses

    from hostsim.plant.coupled import CoupledParams
    from hostsim.scenario import rod_exercise
    from hostsim.system import RIGID_N_PER_M, controller_config

    params = CoupledParams()
    soft = dataclasses.replace(
        params, strap=dataclasses.replace(params.strap, stiffness_N_per_m=5000.0)
    )
    assert controller_config(RunConfig(), lumbar()).supervisor.strap_N_m == 20000
    assert controller_config(RunConfig(coupled=soft), lumbar()).supervisor.strap_N_m == 5000
    rigid = controller_config(RunConfig(plant="independent"), rod_exercise())
    assert rigid.supervisor.strap_N_m == RIGID_N_PER_M


def test_rigid_loads_acceleration_is_no_force_fight():
    # the independent plant's load cells read their loads' acceleration: corrected as strap
    # sag they made an FK residual of 6.3 mm here and a false force-fight stop within 3 s
    from hostsim.scenario import rod_exercise

    cfg = RunConfig(
        duration_s=3.0,
        seed=3,
        plant="independent",
        tracker="backstepping",
        sync="mean_deviation_coupling",
    )
    out = LockstepRunner(rod_exercise(), cfg).run().as_dict()
    assert out["controller_phase"] == "RUN", out["controller"]["stop_reason"]
