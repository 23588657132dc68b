"""Lockstep runs of the whole system with the controller's timebase pushed to its edges.

The emulated drives, the plant and the bus keep host time from 0; only the controller's
timer is offset (an MCU that had been up for a while), so that it crosses 2^31 us (a signed
int32 of microseconds) or 2^32 us (the 32-bit timer) in the middle of the run. The run
must be the same, frame for frame, as with no offset. And heartbeat_period_ms=0 (no
heartbeat, CiA 301) must run, not stall the event loop. Times in integer microseconds.
"""

import pytest

import hostsim.system as system
from firmware.controller import ControllerConfig, ControllerNode
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import nominal
from hostsim.tuning import design_for_plant, design_pd
from protocol import ids

DURATION_S = 0.6
WRAP_AT_US = 300_000  # the controller's timer wraps here, in RUN


def _run(monkeypatch, offset_us=0, **controller_options):
    class OffsetClock(ControllerNode):
        def receive(self, frame, now_us):
            return super().receive(frame, now_us + offset_us)

        def step(self, now_us):
            return super().step(now_us + offset_us)

        def next_step_us(self):
            t = super().next_step_us()
            return None if t is None else t - offset_us

    def controller_config(cfg, scenario):
        tracker = design_pd(cfg.rod_params, cfg.pd_design or design_for_plant(cfg.plant))
        return ControllerConfig(
            tracker, scenario.reference, cycle_us=cfg.cycle_us, **controller_options
        )

    monkeypatch.setattr(system, "ControllerNode", OffsetClock)
    monkeypatch.setattr(system, "controller_config", controller_config)
    runner = LockstepRunner(nominal(), RunConfig(duration_s=DURATION_S, plant="independent"))
    frames = []
    runner.add_listener(lambda frame, t, _sender: frames.append((t, frame.can_id, frame.data)))
    out = runner.run().as_dict()
    return out, frames


@pytest.mark.parametrize("edge", [1 << 31, 1 << 32], ids=["int32", "timer"])
def test_a_run_across_the_controllers_timer_wrap_is_the_same_frame_for_frame(monkeypatch, edge):
    plain, plain_frames = _run(monkeypatch)
    wrapped, wrapped_frames = _run(monkeypatch, offset_us=edge - WRAP_AT_US)
    assert wrapped_frames == plain_frames
    assert wrapped["controller_phase"] == "RUN"
    assert wrapped["controller"] == plain["controller"]
    assert wrapped["rods"] == plain["rods"]
    assert wrapped["faults"] == plain["faults"] == []
    syncs = [t for t, can_id, _d in wrapped_frames if can_id == ids.SYNC]
    assert syncs[0] < WRAP_AT_US < syncs[-1]
    # on the grid across the wrap; delivered at the frame's end, which the SYNC counter
    # byte's stuff bits move by up to 10 us
    bus = wrapped["bus"]
    assert 2000 - 10 <= bus["sync_period_us_min"] <= 2000 <= bus["sync_period_us_max"] <= 2010


def test_heartbeat_period_0_runs_with_no_heartbeat_on_the_bus(monkeypatch):
    out, frames = _run(monkeypatch, heartbeat_period_ms=0)
    assert out["controller_phase"] == "RUN"
    heartbeats = [(t, can_id, d) for t, can_id, d in frames if can_id & 0x780 == 0x700]
    # only the drives' boot-ups: no heartbeat produced by anyone after the set-up
    assert {d for _t, _c, d in heartbeats} == {b"\x00"}
    assert len(heartbeats) == len(ids.DRIVE_NODE_IDS)
    assert out["faults"] == []
