"""Independent-rod plant: four motor-screw actuators, each pushing its own equivalent load.

Each rod is the actuator of hostsim/plant/actuator.py (motor current from its drive's power
stage, shaft friction, the screw's forward/back-drive efficiency loss, end stops, holding
brake) pushing an independent equivalent load (hostsim/plant/params.py, RodLoadParams):

    F = m x'' + c x' + k (x - x_rest) + F0        (compression positive)

Its mass is reflected through the screw into the actuator's inertia, J_eff = J_rotor + m p^2
(p = lead / 2 pi); the actuator sees the static part F_s = c x' + k (x - x_rest) + F0 as
the load force (the screw's loss on the inertial part is neglected). The rod force read-out
(the load cell) is the whole F, with x'' = p (w_new - w) / h over the sub-step, plus an
external push on the rod if one is set (`set_external_force`, fault injection).
hostsim/plant/coupled.py couples the rods through the wearer's trunk instead. Both
implement hostsim.plant.protocol.Plant.

The screw loss is the coupled plant's (hostsim/plant/actuator.py): (1/eta - 1) p |F_s| when the
motor drives the load, (1 - eta_b) p |F_s| when the load back-drives it, sticking like
Coulomb friction also on top of a plugged-in friction object such as LuGre. (Before, this
plant charged (1/eta - 1) p |F_s| both ways and let a LuGre shaft's screw loss act only
while sliding: runs moved slightly with the change.)

Integration: semi-implicit Euler with sub-steps of at most `max_substep_us` (default
100 us: the current loop's time constant of 80 us is integrated exactly, the mechanical
modes are below 100 Hz, and LuGre's presliding mode is stable below 1.4 ms on this
inertia); time is integer microseconds so that runs are deterministic.
"""

from hostsim.plant.actuator import ActuatorReadouts, build_actuators
from hostsim.plant.params import RodParams


class IndependentRodPlant(ActuatorReadouts):
    """Four independent rods; time in integer microseconds (hostsim.plant.protocol.Plant)."""

    def __init__(
        self,
        params: RodParams | None = None,
        initial_lengths_m: tuple[float, ...] | None = None,
        n_rods: int = 4,
        max_substep_us: int = 100,
    ):
        self.params = params or RodParams()
        load = self.params.load
        if initial_lengths_m is None:
            initial_lengths_m = (load.rest_length_m,) * n_rods
        if len(initial_lengths_m) != n_rods:
            raise ValueError("need one initial length per rod")
        if max_substep_us < 1:
            raise ValueError("max_substep_us must be at least 1")
        self.actuators = build_actuators(
            self.params, initial_lengths_m, self.params.reflected_inertia_kg_m2
        )
        self._force = [0.0] * n_rods
        self._peak_force = [0.0] * n_rods
        self.max_substep_us = max_substep_us
        self.now_us = 0
        self.substeps = 0

    def advance_to(self, t_us: int) -> None:
        """Integrate up to t_us (no-op if already there); never goes back in time."""
        load = self.params.load
        m = load.mass_kg
        c = load.damping_N_s_per_m
        k = load.stiffness_N_per_m
        f0 = load.preload_N
        x_rest = load.rest_length_m
        force = self._force
        peak = self._peak_force
        while self.now_us < t_us:
            step_us = min(self.max_substep_us, t_us - self.now_us)
            h = step_us * 1e-6
            for rod, act in enumerate(self.actuators):
                p = act.p
                w = act.w
                static_N = c * (p * w) + k * (act.x_min + p * act.theta - x_rest) + f0
                act.step(static_N, h)
                f = m * (p * (act.w - w) / h) + static_N
                force[rod] = f
                f += act.external_N
                if abs(f) > peak[rod]:
                    peak[rod] = abs(f)
            self.now_us += step_us
            self.substeps += 1

    # Read-outs (truth). Sensors with resolution and noise live in the drives.
    def rod_force_N(self, rod: int) -> float:
        """Force between rod and load (the load cell), inertial part included, plus the
        external push (which starts at once)."""
        return self._force[rod] + self.actuators[rod].external_N

    def truth(self, rod: int) -> dict:
        """Extremes over the run so far; the peak force is the load cell's (with inertia)."""
        return {**self.actuators[rod].truth(), "peak_force_N": self._peak_force[rod]}
