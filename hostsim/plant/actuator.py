"""One motor-screw actuator: the model every plant's rods use, and its drive-facing read-outs.

Per rod: motor angle theta (rad, 0 at the retracted end of the stroke), speed w (rad/s),
the current from the drive's power stage (A, `PowerStage.step(w, h)`; 0 if none is
connected). Actuator length x = x_min + p theta, p = lead / 2 pi. Given the load force F on
the nut (N, compression positive: the load pushes the rod in) over a sub-step h (s):

    J w' = Km i - p F + p S - T_f(w) - T_s(F, w)

- J: the motor-side inertia, the rotor alone by default; hostsim/plant/independent.py adds its
  independent load mass reflected through the screw (m p^2).
- S: the end stops (RodParams.stops), a stiff spring-damper beyond the stroke acting on the
  nut (outward positive); the damper only resists motion further into the stop.
- T_f: shaft friction. Default: Coulomb Fc plus viscous b w (RodParams.friction) with
  Karnopp stick: a shaft at rest stays at rest while the other torques do not exceed the
  Coulomb level, and a speed that would change sign within a sub-step stops at zero.
  Pluggable: any object with `step(w, h) -> torque` (against +w, held over the sub-step,
  its state advanced by h at speed w), e.g. hostsim.plant.friction.LuGre; then Fc and b are not
  used (LuGre has its own sigma2).
- T_s: the screw's efficiency as a load-dependent Coulomb loss, so that it costs energy in
  both directions instead of creating it when back-driven (a constant factor 1/eta would
  hand the motor 1/eta times the power the load delivers while back-driving). Driving the
  load (w and F of the same sign) the motor needs p F / eta: loss (1/eta - 1) p |F|;
  back-driven it receives eta_b p F: loss (1 - eta_b) p |F|. eta = RodParams.screw.efficiency
  (0.9, DESIGN.md); eta_b defaults to 2 - 1/eta = 0.889, the usual ball-screw back-drive
  estimate (the two losses are then equal). The loss sticks like Coulomb friction
  (Karnopp), on top of a plugged-in friction object too; a screw efficiency of 1 leaves all
  friction to the plugged object.
- External push (`external_N`, N, compression positive; host-side fault injection sets it,
  hostsim/faults/): a force on the rod from outside, added to the load on the nut. The
  plants add it to their load-cell read-out (rod_force_N); it does not act on the trunk.
- Holding brake (`braked`): an ideal brake on the shaft, which stops and stays at its angle
  whatever the torque; the power stage and a plugged friction object still run.

Integration: semi-implicit Euler, the speed first from the torques at the start of the
sub-step, then the angle with the new speed. The step also keeps the rod's record of its
extremes (length range, peak |F|, peak |motor torque|) for `truth`.

Cost: the plants call `Actuator.step` once per rod and sub-step from their own loops; it
reads only the slots its branch needs. The coupled plant's sub-step costs 4 to 8 % more
than with its former generated, unrolled copy of this code, the independent plant's about
the same as before (bench/bench_plant.py measures the plants).
"""

from __future__ import annotations

from hostsim.drive.power_stage import PowerStage
from hostsim.plant.params import RodParams


class Actuator:
    """One rod's motor, shaft friction, screw and end stops; state theta (rad), w (rad/s)."""

    __slots__ = (
        "p",
        "km",
        "fc",
        "b",
        "loss_fwd",
        "loss_back",
        "j",
        "j_inv",
        "x_min",
        "x_max",
        "k_stop",
        "c_stop",
        "theta",
        "w",
        "stage",
        "stage_step",
        "friction",
        "friction_step",
        "braked",
        "external_N",
        "min_length_m",
        "max_length_m",
        "peak_force_N",
        "peak_torque_Nm",
    )

    def __init__(
        self,
        params: RodParams,
        length_m: float,
        inertia_kg_m2: float | None = None,
        back_efficiency: float | None = None,
    ):
        """Actuator at rest at length_m; inertia_kg_m2 defaults to the rotor's; the screw's
        back-drive efficiency to 2 - 1/eta."""
        p = params.screw.m_per_rad
        eta = params.screw.efficiency
        eta_b = back_efficiency if back_efficiency is not None else 2.0 - 1.0 / eta
        if not (0.0 < eta <= 1.0 and 0.0 < eta_b <= 1.0):
            raise ValueError("screw efficiencies must be in (0, 1]")
        j = params.motor.rotor_inertia_kg_m2 if inertia_kg_m2 is None else inertia_kg_m2
        self.p = p
        self.km = params.motor.torque_constant_Nm_per_A
        self.fc = params.friction.coulomb_Nm
        self.b = params.friction.viscous_Nm_s_per_rad
        self.loss_fwd = p * (1.0 / eta - 1.0)
        self.loss_back = p * (1.0 - eta_b)
        self.j = j
        self.j_inv = 1.0 / j
        self.x_min = params.stops.min_length_m
        self.x_max = params.stops.max_length_m
        self.k_stop = params.stops.stiffness_N_per_m
        self.c_stop = params.stops.damping_N_s_per_m
        self.theta = (length_m - self.x_min) / p
        self.w = 0.0
        self.stage: PowerStage | None = None
        self.stage_step = None
        self.friction = None
        self.friction_step = None
        self.braked = False
        self.external_N = 0.0
        x = self.x_min + p * self.theta
        self.min_length_m = x
        self.max_length_m = x
        self.peak_force_N = 0.0
        self.peak_torque_Nm = 0.0

    def connect(self, stage: PowerStage | None) -> None:
        self.stage = stage
        self.stage_step = stage.step if stage is not None else None

    def set_friction(self, friction) -> None:
        """A `step(w, h) -> torque` object; None restores Coulomb + viscous friction."""
        self.friction = friction
        self.friction_step = friction.step if friction is not None else None

    def set_brake(self, engaged: bool) -> None:
        self.braked = bool(engaged)
        if engaged:
            self.w = 0.0

    def length_m(self) -> float:
        return self.x_min + self.p * self.theta

    def motor_torque_Nm(self) -> float:
        stage = self.stage
        return self.km * (stage.current_A if stage is not None else 0.0)

    def step(self, f: float, h: float) -> None:
        """Advance one sub-step h (s) under the load force f (N, compression positive), to
        which the external push is added."""
        f += self.external_N
        w = self.w
        p = self.p
        stage_step = self.stage_step
        i_a = stage_step(w, h) if stage_step is not None else 0.0
        km = self.km
        x_min = self.x_min
        x = x_min + p * self.theta
        tau = km * i_a - p * f
        if x < x_min:
            v = p * w
            tau += p * (self.k_stop * (x_min - x) - (self.c_stop * v if v < 0.0 else 0.0))
        elif x > self.x_max:
            v = p * w
            tau -= p * (self.k_stop * (x - self.x_max) + (self.c_stop * v if v > 0.0 else 0.0))
        friction_step = self.friction_step
        if friction_step is None:
            tau -= self.b * w
            base = self.fc
        else:
            tau -= friction_step(w, h)
            base = 0.0
        af = f if f >= 0.0 else -f
        if self.braked:
            w = 0.0
        elif w == 0.0:
            if tau > 0.0:
                lev = base + (self.loss_fwd if f > 0.0 else self.loss_back) * af
                w = (tau - lev) * (h * self.j_inv) if tau > lev else 0.0
            elif tau < 0.0:
                lev = base + (self.loss_fwd if f < 0.0 else self.loss_back) * af
                w = (tau + lev) * (h * self.j_inv) if -tau > lev else 0.0
        elif w > 0.0:
            lev = base + (self.loss_fwd if f > 0.0 else self.loss_back) * af
            w += (tau - lev) * (h * self.j_inv)
            if w < 0.0 and lev > 0.0:
                w = 0.0
        else:
            lev = base + (self.loss_fwd if f < 0.0 else self.loss_back) * af
            w += (tau + lev) * (h * self.j_inv)
            if w > 0.0 and lev > 0.0:
                w = 0.0
        self.w = w
        theta = self.theta + h * w
        self.theta = theta
        x = x_min + p * theta
        if x < self.min_length_m:
            self.min_length_m = x
        elif x > self.max_length_m:
            self.max_length_m = x
        if af > self.peak_force_N:
            self.peak_force_N = af
        t_m = km * i_a if i_a >= 0.0 else -km * i_a
        if t_m > self.peak_torque_Nm:
            self.peak_torque_Nm = t_m

    def truth(self) -> dict:
        """Extremes over the run so far: the actuator's own record, independent of sensors."""
        return {
            "min_length_mm": self.min_length_m * 1e3,
            "max_length_mm": self.max_length_m * 1e3,
            "peak_force_N": self.peak_force_N,
            "peak_torque_mNm": self.peak_torque_Nm * 1e3,
        }


class ActuatorReadouts:
    """The drive-facing part of the plant protocol (hostsim/plant/protocol.py) for plants
    whose rods are `self.actuators`, a list of Actuator."""

    actuators: list[Actuator]

    def connect_power_stage(self, rod: int, stage: PowerStage) -> None:
        self.actuators[rod].connect(stage)

    def set_shaft_friction(self, rod: int, friction) -> None:
        """Plug a friction object (`step(w, h) -> torque against +w`) into one shaft;
        None restores the default Coulomb + viscous friction."""
        self.actuators[rod].set_friction(friction)

    def set_holding_brake(self, rod: int, engaged: bool = True) -> None:
        """An ideal holding brake on the motor shaft: engaged, the shaft stops and stays at
        its angle whatever the torque (tests hold actuators at fixed lengths with it)."""
        self.actuators[rod].set_brake(engaged)

    def set_external_force(self, rod: int, force_N: float) -> None:
        """An external push on rod (N, compression positive) from now on; 0 removes it."""
        self.actuators[rod].external_N = float(force_N)
        self._forces_fresh = False  # the coupled plant's cached read-outs include the push

    def motor_angle_rad(self, rod: int) -> float:
        return self.actuators[rod].theta

    def motor_speed_rad_s(self, rod: int) -> float:
        return self.actuators[rod].w

    def rod_length_m(self, rod: int) -> float:
        """Actuator length x_i (what the encoder measures)."""
        return self.actuators[rod].length_m()

    def motor_torque_Nm(self, rod: int) -> float:
        return self.actuators[rod].motor_torque_Nm()

    def truth(self, rod: int) -> dict:
        """Extremes over the run so far (min/max length mm, peak force N, peak torque mNm)."""
        return self.actuators[rod].truth()


def build_actuators(
    params: RodParams,
    lengths_m,
    inertia_kg_m2: float | None = None,
    back_efficiency: float | None = None,
    shaft_friction=None,
) -> list[Actuator]:
    """One Actuator per initial length; shaft_friction: None, a sequence of friction objects,
    or a factory rod -> object."""
    acts = [Actuator(params, x, inertia_kg_m2, back_efficiency) for x in lengths_m]
    if shaft_friction is not None:
        for rod, act in enumerate(acts):
            act.set_friction(
                shaft_friction(rod) if callable(shaft_friction) else shaft_friction[rod]
            )
    return acts
