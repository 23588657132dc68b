"""The four actuators' state in lists for the plant's fused sub-step loop (coupled.py).

The sub-step of one rod is three objects' steps: the power stage's current loop
(hostsim/drive/power_stage.py), the shaft friction (hostsim/plant/friction.py, LuGre) and
the motor line (hostsim/plant/actuator.py). Calling them costs more than their arithmetic
(40 rod sub-steps per 2 ms cycle), so the coupled plant's loop does the same arithmetic
inline, in the same order (the results are bit-identical: tests/hostsim/
test_plant_kernel.py), on the state `pack_rods` copies into lists, and `unpack_rods`
writes back after the last sub-step.

Only the common case is fused: a power stage that is off or in torque mode (braking runs
its speed loop: the general path) and the default Coulomb friction or a `LuGre`. For
anything else `pack_rods` returns None and the plant steps the objects one by one.
Nothing else runs between the sub-steps of one advance (the drives see the plant only
between advances), so the copies cannot go stale.

Units as in the objects: rad, rad/s, A, N, N m, s.
"""

from hostsim.drive import power_stage
from hostsim.plant.friction import LuGre


class Rods:
    """Per rod (lists of four): constants, and the state the sub-steps advance."""

    __slots__ = ("const", "theta", "w", "current", "z", "zdot", "fric_torque", "limited")
    __slots__ += ("min_len", "max_len", "peak_force", "peak_torque", "h_last", "decay_last")


def pack_rods(actuators) -> Rods | None:
    rods = Rods()
    rods.const = []
    for act in actuators:
        stage = act.stage
        if stage is None:
            stage_c = (False, 0.0, False, 1.0, 1.0, 1.0, 0.0)
        elif stage.mode == power_stage.BRAKE:
            return None
        else:
            ref = stage.current_ref_A
            if stage.polarity < 0:
                ref = -ref
            stage_c = (
                True,
                ref,
                stage.mode == power_stage.OFF,
                stage.tau_s,
                stage.motor.resistance_ohm,
                stage.params.bus_voltage_V,
                stage.motor.back_emf_V_s_per_rad,
            )
        fr = act.friction
        if fr is None:
            fric_c = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        elif type(fr) is LuGre:
            fric_c = (True, fr.mu, fr.v, fr._s0, fr._s1, fr._s2, fr._fc, fr._dfs, fr._inv_ws)
        else:
            return None
        rods.const.append(
            (
                act.km,
                act.p,
                act.x_min,
                act.x_max,
                act.k_stop,
                act.c_stop,
                act.b,
                act.fc,
                act.loss_fwd,
                act.loss_back,
                act.j_inv,
                act.braked,
                act.external_N,
            )
            + stage_c
            + fric_c
        )
    rods.theta = [act.theta for act in actuators]
    rods.w = [act.w for act in actuators]
    rods.current = [act.stage.current_A if act.stage is not None else 0.0 for act in actuators]
    rods.limited = [act.stage.limited if act.stage is not None else False for act in actuators]
    rods.z = [act.friction.z if act.friction is not None else 0.0 for act in actuators]
    rods.zdot = [act.friction.zdot if act.friction is not None else 0.0 for act in actuators]
    rods.fric_torque = [
        act.friction.torque if act.friction is not None else 0.0 for act in actuators
    ]
    rods.min_len = [act.min_length_m for act in actuators]
    rods.max_len = [act.max_length_m for act in actuators]
    rods.peak_force = [act.peak_force_N for act in actuators]
    rods.peak_torque = [act.peak_torque_Nm for act in actuators]
    rods.h_last = None
    rods.decay_last = None
    return rods


def unpack_rods(rods: Rods, actuators) -> None:
    for i, act in enumerate(actuators):
        act.theta = rods.theta[i]
        act.w = rods.w[i]
        act.min_length_m = rods.min_len[i]
        act.max_length_m = rods.max_len[i]
        act.peak_force_N = rods.peak_force[i]
        act.peak_torque_Nm = rods.peak_torque[i]
        stage = act.stage
        if stage is not None:
            stage.current_A = rods.current[i]
            stage.limited = rods.limited[i]
            if rods.h_last is not None:
                stage._h_cached = rods.h_last
                stage._decay = rods.decay_last[i]
        fr = act.friction
        if fr is not None:
            fr.z = rods.z[i]
            fr.zdot = rods.zdot[i]
            fr.torque = rods.fric_torque[i]
