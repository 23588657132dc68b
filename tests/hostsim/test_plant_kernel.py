"""The coupled plant's fused sub-step loop (hostsim/plant/actuator_kernel.py) gives the same
floats, bit for bit, as stepping the power stage, friction and actuator objects one by one:
under torque, with an open bridge, a runaway polarity, no stage, a holding brake, an
external push, the end stops, LuGre and Coulomb friction."""

import numpy as np
import pytest

from hostsim.drive.power_stage import PowerStage
from hostsim.plant import actuator_kernel, coupled
from hostsim.plant.coupled import CoupledPlant
from hostsim.plant.friction import LuGre, LuGreParams
from hostsim.plant.params import MotorParams, PowerStageParams

LENGTHS = (0.27157,) * 4


def _plant(friction, stages):
    plant = CoupledPlant(None, LENGTHS)
    out = []
    for rod in range(4):
        if friction == "lugre":
            lugre = LuGre(LuGreParams(), mu=1.0 + 0.1 * rod, v=0.9 + 0.05 * rod)
            plant.set_shaft_friction(rod, lugre)
        if rod in stages:
            stage = PowerStage(PowerStageParams(), MotorParams())
            plant.connect_power_stage(rod, stage)
            out.append(stage)
        else:
            out.append(None)
    return plant, out


def _state(plant):
    acts = plant.actuators
    state = [plant._q, plant._r, plant._om, plant.now_us, plant.substeps, plant.platform_truth()]
    for act in acts:
        state.append((act.theta, act.w, act.truth()))
        if act.stage is not None:
            state.append((act.stage.current_A, act.stage.limited))
        if act.friction is not None:
            state.append((act.friction.z, act.friction.zdot, act.friction.torque))
    return state


def _drive(plant, stages, rng, case, t_end_us=60_000):
    """Commands that change every 2 ms (as the drives do), irregular advance instants."""
    t = 0
    while t < t_end_us:
        for rod, stage in enumerate(stages):
            if stage is None:
                continue
            stage.command_torque(float(rng.uniform(-0.4, 0.4)))
            if case == "off" and rod == 1:
                stage.off()
            if case == "runaway" and rod == 2:
                stage.polarity = -1
        if case == "push":
            plant.set_external_force(0, float(rng.uniform(-300.0, 300.0)))
        if case == "brake":
            plant.set_holding_brake(3, t > 20_000)
        t += int(rng.integers(150, 2000))
        plant.advance_to(t)


CASES = ["torque", "off", "runaway", "push", "brake", "stops"]


@pytest.mark.parametrize("friction", ["lugre", "coulomb"])
@pytest.mark.parametrize("case", CASES)
def test_fused_loop_is_bit_identical_to_the_objects(monkeypatch, friction, case):
    stages_on = (0, 1, 2, 3) if case != "off" else (0, 1, 2)
    runs = []
    for fused in (True, False):
        if not fused:
            monkeypatch.setattr(coupled, "pack_rods", lambda actuators: None)
        plant, stages = _plant(friction, stages_on)
        if case == "stops":  # start at the lower stop, pushed into it
            for act in plant.actuators:
                act.theta = (act.x_min - 0.002 - act.x_min) / act.p
        _drive(plant, stages, np.random.default_rng(7), case)
        runs.append(_state(plant))
    assert runs[0] == runs[1]


def test_a_braking_stage_takes_the_general_path():
    plant, stages = _plant("lugre", (0, 1, 2, 3))
    assert actuator_kernel.pack_rods(plant.actuators) is not None
    stages[2].brake(1.0, 100.0)
    assert actuator_kernel.pack_rods(plant.actuators) is None


def test_batched_draws_are_the_scalar_draws():
    from hostsim.drive.sensors import NOISE_BATCH, LoadCell
    from hostsim.system import NodeSlot

    slot = NodeSlot(None, "drives", (80, 120), np.random.default_rng(3))
    scalar = np.random.default_rng(3)
    assert [slot.response_delay_us() for _ in range(200)] == [
        int(scalar.integers(80, 121)) for _ in range(200)
    ]
    cell = LoadCell(np.random.default_rng(4), 0.5, 2.0)
    scalar = np.random.default_rng(4)
    bias = 2.0 * float(scalar.standard_normal())
    readings = [cell.read(100.0) for _ in range(3 * NOISE_BATCH)]
    expected = [
        round((100.0 + bias + 0.5 * scalar.standard_normal()) * 10) for _ in range(3 * NOISE_BATCH)
    ]
    assert readings == expected
