"""Coupled plant: four motor-screw actuators, compliant rods/straps, the waist platform and trunk.

Drop-in for `hostsim.plant.independent.IndependentRodPlant`: both implement the drive-facing
hostsim.plant.protocol.Plant; this one also PlatformPlant (posture, angular velocity,
internal force, platform truth) and more read-outs (energy, moment map, modes). The
actuators are hostsim/plant/actuator.py's, the rotation and moment-map helpers
hostsim/rigid_body.py's. Time is integer microseconds.

Frames and signs
----------------
Fixed (pelvis) frame at O, z up; A_i fixed, B_i' in the body (waist) frame, both from a
`firmware.geometry.Geometry` (um -> m; default: the crossed layout of GEOMETRY.md).
R = Rz(alpha) Ry(beta) Rx(gamma) maps body to fixed coordinates. Body axes: x lateral
flexion (gamma), y flexion/extension (beta), z axial rotation (alpha). The orientation is
integrated as a unit quaternion (no Euler-angle singularity); angles are only a read-out.

Model (per rod i, motor angle th_i, speed w_i; platform R, body angular velocity om)
---------------------------------------------------------------------------------------
  actuator length   x_i = x_min + p th_i,           p = lead / 2 pi (2 mm/rev)
  geometric length  l_i = |R B_i' - A_i|,  l_i' = m_i . om,  m_i = (a_i x B_i') / l_i
                    (a_i = R^T A_i; m_i is the moment about O of a unit push along the
                    rod, body frame: column i of the 3x4 moment map G)
  rod/strap force   F_i = k (x_i - l_i) + c (x_i' - l_i')     compression (push) positive
  motor             J w_i' = Km i_i - p (F_i - S_i) - T_f,i - T_s,i
  platform          I om' + om x (I om) = sum_i F_i m_i + M_g + M_p + R^T M_d(t)

The motor line is hostsim/plant/actuator.py's model (J the rotor inertia alone), in short:
- i_i: the drive's power stage current (`PowerStage.step(w, h)`, exact first-order loop,
  current and bus-voltage limits); 0 if no stage is connected.
- S_i: end stop of the actuator (165 and 335 mm), a stiff spring-damper acting on the nut
  (outward positive), k_stop 5e7 N/m, c_stop 2e4 N s/m.
- T_f,i: shaft friction. Default: Coulomb Fc 10 mNm plus viscous 2e-5 N m s/rad
  (FrictionParams), with Karnopp stick. Pluggable: any object with `step(w, h) -> torque`,
  e.g. `hostsim.plant.friction.LuGre` (`shaft_friction`, `set_shaft_friction`).
- T_s,i: the screw's efficiency as a load-dependent Coulomb loss, (1/eta - 1) p |F| when
  the motor drives the load, (1 - eta') p |F| when back-driven (eta = 0.9, eta' defaults to
  2 - 1/eta = 0.889; `CoupledParams.back_efficiency`), so that a back-driven screw never
  makes energy.
- M_g: gravity of the upper body, m = 40 kg at c = (0, 0, 0.2) m in the body frame
  (de Leva 1996 estimates, DESIGN.md), scaled by (1 - muscle_share): the wearer's own
  muscles are an ideal, instantaneous compensation of `muscle_share` of the gravity moment
  (default 0.75, PAPER-NOTES.md section B: the device carries a quarter of the upper body's
  gravity moment, and the braked trunk sags at most 1.8 deg at the default exercise's
  corners, tests/hostsim/test_plant_braked_sag.py; at 0.5 it sags 12.8 deg; 1 removes gravity, 0
  leaves the wearer limp).
- M_p: passive trunk damping -C om (28 N m s/rad about each body axis, DESIGN.md) and
  passive stiffness about the neutral posture, k_pass = 15 N m/rad about each axis (about
  0.25 N m/deg: Gombatto et al. 2008, passive lateral bending stiffness in the first
  quarter of the range, as tabulated in the review PMC9293810; in flexion the neutral zone
  is softer still, Beach et al. 2005; passive stiffness rises steeply near the end of the
  range, which this linear default leaves out). The stiffness is conservative at any angle:
  V = tr(Km (I - R)) / 2 with Km = diag(sum k - 2 k_j), moment -vee(Km R - R^T Km) / 2, which
  is -k_j phi_j for small rotations phi (exactly -k sin(phi) for a rotation by phi about one axis).
- M_d(t): disturbance moment, a callable t_s -> (Mx, My, Mz) in the fixed frame (default
  none), plus a constant external moment `set_external_moment((Mx, My, Mz))` (fixed frame,
  N m; fault injection pushes the trunk with it).
- External push on a rod (`set_external_force`, fault injection): added to the load on the
  nut and to the load-cell read-out (`rod_force_N`, `rod_forces_N`), not to the trunk: it
  stands for someone pushing on the rod itself.
- I: inertia about O in the body frame, (3.7, 3.6, 0.6) kg m^2 (lateral, flexion, axial;
  de Leva 1996 via DESIGN.md).

Rod/strap: k = 20 kN/m (DESIGN.md: strap and soft-tissue compliance) and c = 200 N s/m:
a damping ratio of about 0.12 for the rotor-on-strap mode (rotor inertia reflected
through the screw, J / p^2 = 34 kg: c_crit = 2 sqrt(k J / p^2) = 1.65 kN s/m), in the
0.1-0.2 range of soft-tissue and webbing loss factors; its share of the trunk's damping
(c sum m_i m_i^T, about 1.4 N m s/rad in flexion) is small against the trunk's own 28.
These are PAPER-NOTES.md section B's decided defaults (20 kN/m, sensitivity range 10-50).
Bilateral by default: each limb is spherical-prismatic-spherical (the paper's Fig. 2 and
its screw analysis), which carries tension as well as compression, and a tight waist belt
carries moderate tension by friction. `StrapParams(no_tension=True)` makes the coupling
push-only (F = max(0, k d + c d')): straps that go slack.

Internal force
--------------
At any posture the 3x4 moment map G has (away from singularities) a one-dimensional null
space n (unit, sign chosen so that sum n > 0). The rod forces' component along n moves
nothing but squeezes the wearer (its net push is carried by the spine at O):
`internal_force_N()` = n . F (signed, positive = squeezing), which equals the norm of the
min-norm residual F - G^+ (G F). At the neutral posture n = (1, 1, 1, 1) / 2: equal forces
f in all rods give 2 f. `internal_force_vector_N()` is the component itself, (n . F) n.

Integration and sub-step
------------------------
Semi-implicit (symplectic) Euler at sub-steps of at most `max_substep_us` (default 100 us),
one step for all rods and the platform: forces from the state at the start of the step,
velocities updated, then positions with the new velocities; the orientation by the exact
quaternion exponential of the new body rate over the step, then renormalised. The current
loop is integrated exactly by the power stage. `modal_frequencies_rad_s()` gives the
linearised undamped modes (actuators free, friction left out). At the neutral posture with
the defaults: four rotor-on-strap modes of 24 to 31 rad/s (the rotor reflected through the
screw, J / p^2 = 34 kg, on 20 kN/m), and three trunk modes that are slow (4 rad/s axial) or
unstable (1.1 rad/s, flexion and lateral: the modelled quarter of gravity still beats the
passive stiffness once the actuators yield, which the controller has to prevent; 2.5 rad/s
at a muscle share of 0.5); with the actuators held the trunk rocks on the straps at 6.1
(flexion), 10 (lateral) and 19 (axial) rad/s. These are far below the faster rates that set
the step: the end-stop contact, omega = sqrt(k_stop p^2 / J) = 1.2e3 rad/s (h omega = 0.12),
the quick-stop speed loop 0.05 A s/rad * Km / J = 7.8e2 1/s (h a = 0.08), the back-EMF
damping at the voltage limit Km Ke / (Ra J) = 3.4e2 1/s (0.03), and a plugged LuGre
presliding mode on the bare rotor, 1.7e3 rad/s (h omega = 0.17; h_crit = 0.48 ms,
hostsim/plant/friction.py). Semi-implicit Euler is stable for h omega < 2: the fastest of these
stays below a tenth of that limit, and the structural modes (h omega < 0.004) carry a phase
error of (h omega)^2 / 24 < 1e-6 per radian and an energy wobble of order h omega
(tests/hostsim/test_coupled_plant.py checks passivity against that bound). 100 us, as in
independent.py, also keeps the Karnopp stick resolution unchanged; 25 us changes a free
run's posture by less than 1e-4 rad. Runs (hostsim/system.py, RunConfig.plant_substep_us)
use 200 us, which doubles each h omega above (LuGre presliding 0.34 at nominal mu, v; its
h_crit is at least 0.38 ms over the drift's range): still inside the limits, at half the
cost; against 100 us a 25 s default run's tracking error changes by under 0.01 mm rms and
0.06 mm max, its rod extremes by under 0.15 mm, peak rod forces by under 1 %
(tests/system/test_plant_substep.py).

Cost: the platform in plain Python floats held in locals (numpy on 3-vectors would cost
more than it computes), a plain loop over the four rods: geometry and strap force inline,
then the rod's `Actuator.step`. This costs 6 to 8 % more per sub-step than the loop it
replaced, which was generated from a template and unrolled over the rods (measured in one
process, old and new interleaved, best 2 ms cycle of 500 each, CPython 3.11); the results
are bit-identical. bench/bench_plant.py measures the plants against IndependentRodPlant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from firmware.geometry import DEFAULT_GEOMETRY, Geometry
from hostsim.plant.actuator import ActuatorReadouts, build_actuators
from hostsim.plant.params import RodParams, TrunkParams
from hostsim.rigid_body import (
    euler_rate_matrix,
    geometry_m,
    moment_arms_body,
    null_vector,
    posture_from_rotation,
    quaternion_from_posture,
    rotation_from_quaternion,
)

__all__ = [  # re-exported: tests and tools import the rigid-body helpers from here too
    "CoupledParams",
    "CoupledPlant",
    "StrapParams",
    "TrunkParams",
    "geometry_m",
    "moment_arms_body",
    "null_vector",
    "posture_from_rotation",
    "quaternion_from_posture",
    "rotation_from_quaternion",
]


@dataclass(frozen=True)
class StrapParams:
    """Compliant coupling between actuator and platform (per rod)."""

    stiffness_N_per_m: float = 20e3
    damping_N_s_per_m: float = 200.0
    no_tension: bool = False  # True: push-only (a slack strap carries no tension)


@dataclass(frozen=True)
class CoupledParams:
    rod: RodParams = field(default_factory=RodParams)
    strap: StrapParams = field(default_factory=StrapParams)
    trunk: TrunkParams = field(default_factory=TrunkParams)
    geometry: Geometry = DEFAULT_GEOMETRY
    back_efficiency: float | None = None  # screw back-drive efficiency; None: 2 - 1/eta


class CoupledPlant(ActuatorReadouts):
    """Four actuators on compliant rods driving the waist platform; integer-us time.

    Implements hostsim.plant.protocol.Plant and PlatformPlant (posture, platform truth).

    `params` is a CoupledParams, or a RodParams (then the other parts are the defaults) so
    that `CoupledPlant(cfg.rod_params, initial_lengths_m, max_substep_us=...)` works where
    IndependentRodPlant is built today (RodParams.load is not used: the platform is the
    load). Initial state at rest: actuator lengths `initial_lengths_m` (default: the
    geometric lengths of the initial posture); posture `initial_posture_rad` (default: the
    forward kinematics of the initial lengths, so the straps start relaxed; neutral if no
    lengths are given either); platform rate `initial_angular_velocity_rad_s` (body frame).
    `disturbance_Nm(t_s)` is a moment on the trunk in the fixed frame; `shaft_friction` a
    sequence of four friction objects or a factory rod -> object (`step(w, h)` as
    hostsim.plant.friction.LuGre); `record_interval_us` the sampling of `platform_truth` (0: off).
    """

    def __init__(
        self,
        params: CoupledParams | RodParams | None = None,
        initial_lengths_m: Sequence[float] | None = None,
        n_rods: int = 4,
        max_substep_us: int = 100,
        *,
        initial_posture_rad: Sequence[float] | None = None,
        initial_angular_velocity_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
        disturbance_Nm: Callable[[float], Sequence[float]] | None = None,
        shaft_friction: Sequence | Callable[[int], object] | None = None,
        record_interval_us: int = 1000,
    ):
        if isinstance(params, RodParams):
            params = CoupledParams(rod=params)
        self.params = params or CoupledParams()
        if n_rods != 4:
            raise ValueError("the coupled plant has four rods")
        if max_substep_us < 1:
            raise ValueError("max_substep_us must be at least 1")
        p_all = self.params
        rp = p_all.rod
        self.a_pts, self.b_pts = geometry_m(p_all.geometry)
        if initial_posture_rad is None:
            if initial_lengths_m is None:
                initial_posture_rad = (0.0, 0.0, 0.0)
            else:
                initial_posture_rad = _posture_for_lengths(
                    initial_lengths_m, np.array(self.a_pts), np.array(self.b_pts)
                )
        self._q = quaternion_from_posture(*initial_posture_rad)
        self._r = rotation_from_quaternion(self._q)
        self._om = tuple(float(v) for v in initial_angular_velocity_rad_s)
        if len(self._om) != 3:
            raise ValueError("the angular velocity has three components (body frame)")
        _, lengths = moment_arms_body(self._r, self.a_pts, self.b_pts)
        if initial_lengths_m is None:
            initial_lengths_m = lengths
        if len(initial_lengths_m) != 4:
            raise ValueError("need one initial length per rod")

        # constants
        self._p = rp.screw.m_per_rad
        self._x_min = rp.stops.min_length_m
        self._x_max = rp.stops.max_length_m
        self._k_stop = rp.stops.stiffness_N_per_m
        self._j = rp.motor.rotor_inertia_kg_m2
        self._k = p_all.strap.stiffness_N_per_m
        self._c = p_all.strap.damping_N_s_per_m
        self._no_tension = p_all.strap.no_tension
        tr = p_all.trunk
        self._inertia = tuple(float(v) for v in tr.inertia_kg_m2)
        self._weight = tr.gravity_weight_N
        self._com = tuple(float(v) for v in tr.com_m)
        self._damp = tuple(float(v) for v in tr.damping_Nm_s_per_rad)
        kx, ky, kz = (float(v) for v in tr.stiffness_Nm_per_rad)
        ks = kx + ky + kz
        self._kmat = (ks - 2.0 * kx, ks - 2.0 * ky, ks - 2.0 * kz)
        self.disturbance_Nm = disturbance_Nm
        self.external_moment_Nm: tuple[float, float, float] | None = None

        # state: the actuators (hostsim/plant/actuator.py, rotor inertia only) and the platform
        self.actuators = build_actuators(
            rp,
            initial_lengths_m,
            back_efficiency=p_all.back_efficiency,
            shaft_friction=shaft_friction,
        )
        # per rod for the sub-step loop: A_i, B_i' and the actuator, flat
        self._rods = tuple(
            (*a, *b, act) for a, b, act in zip(self.a_pts, self.b_pts, self.actuators, strict=True)
        )
        self._force = [0.0] * 4
        self.max_substep_us = max_substep_us
        self.now_us = 0
        self.substeps = 0

        # platform truth records
        self.record_interval_us = record_interval_us
        self._next_record_us = 0
        self._posture_min = [math.inf] * 3
        self._posture_max = [-math.inf] * 3
        self._peak_internal = 0.0
        self._min_internal = 0.0
        self._peak_rate = 0.0
        self._update_forces()
        self._record_platform()
        self._next_record_us = record_interval_us

    # -- drive-facing interface (hostsim/plant/protocol.py; the rest in ActuatorReadouts) -----
    def set_holding_brake(self, rod: int, engaged: bool = True) -> None:
        super().set_holding_brake(rod, engaged)
        self._forces_fresh = False  # the strap damper sees the stopped shaft

    def advance_to(self, t_us: int) -> None:
        """Integrate up to t_us (no-op if already there); never goes back in time."""
        if self.now_us < t_us:
            _advance(self, t_us)

    def set_external_moment(self, moment_Nm: Sequence[float] | None) -> None:
        """A constant moment on the trunk (fixed frame, N m) from now on; None removes it."""
        if moment_Nm is None or not any(moment_Nm):
            self.external_moment_Nm = None
        else:
            mx, my, mz = (float(v) for v in moment_Nm)
            self.external_moment_Nm = (mx, my, mz)

    # -- read-outs (truth; sensors live in the drives) ------------------------------------
    def rod_force_N(self, rod: int) -> float:
        """Strap force between rod and platform (the load cell), compression positive."""
        if not self._forces_fresh:
            self._update_forces()
        return self._force[rod]

    # -- platform read-outs -----------------------------------------------------------------
    def posture_rad(self) -> tuple[float, float, float]:
        """(alpha, beta, gamma) of the platform, R = Rz(alpha) Ry(beta) Rx(gamma)."""
        return posture_from_rotation(self._r)

    def rotation_matrix(self) -> np.ndarray:
        return np.array(self._r, dtype=float).reshape(3, 3)

    def quaternion(self) -> tuple[float, float, float, float]:
        return self._q

    def angular_velocity_rad_s(self, frame: str = "body") -> tuple[float, float, float]:
        """Platform angular velocity in the body frame (default) or the fixed frame."""
        if frame == "body":
            return self._om
        if frame != "world":
            raise ValueError("frame is 'body' or 'world'")
        r = self._r
        wx, wy, wz = self._om
        return (
            r[0] * wx + r[1] * wy + r[2] * wz,
            r[3] * wx + r[4] * wy + r[5] * wz,
            r[6] * wx + r[7] * wy + r[8] * wz,
        )

    def posture_rates_rad_s(self) -> tuple[float, float, float]:
        """(alpha', beta', gamma') from the angular velocity (singular at beta = +-90 deg)."""
        e = euler_rate_matrix(self.posture_rad())
        return tuple(float(v) for v in np.linalg.solve(e, self.angular_velocity_rad_s("world")))

    def geometric_lengths_m(self) -> list[float]:
        """l_i(R) = |R B_i' - A_i|: the rod lengths the platform posture implies."""
        return moment_arms_body(self._r, self.a_pts, self.b_pts)[1]

    def moment_map(self, frame: str = "world") -> np.ndarray:
        """The 3x4 map G from rod forces (compression positive) to moments about O."""
        cols, _ = moment_arms_body(self._r, self.a_pts, self.b_pts)
        g = np.array(cols, dtype=float).T
        if frame == "body":
            return g
        if frame != "world":
            raise ValueError("frame is 'body' or 'world'")
        return self.rotation_matrix() @ g

    def rod_forces_N(self) -> tuple[float, float, float, float]:
        if not self._forces_fresh:
            self._update_forces()
        return tuple(self._force)

    def internal_force_N(self) -> float:
        """Signed size of the rod forces' null-space component n . F (N, + = squeezing)."""
        cols, _ = moment_arms_body(self._r, self.a_pts, self.b_pts)
        n = null_vector(cols)
        f = self.rod_forces_N()
        return n[0] * f[0] + n[1] * f[1] + n[2] * f[2] + n[3] * f[3]

    def internal_force_vector_N(self) -> tuple[float, float, float, float]:
        """The rod forces' component that produces no moment about O, (n . F) n."""
        cols, _ = moment_arms_body(self._r, self.a_pts, self.b_pts)
        n = null_vector(cols)
        f = self.rod_forces_N()
        s = n[0] * f[0] + n[1] * f[1] + n[2] * f[2] + n[3] * f[3]
        return (s * n[0], s * n[1], s * n[2], s * n[3])

    def joint_force_N(self) -> np.ndarray:
        """Net push of the four rods on the trunk (fixed frame), which the spine carries at O
        together with the weight."""
        a = np.array(self.a_pts)
        pts = np.array(self.b_pts) @ self.rotation_matrix().T
        d = pts - a
        u = d / np.linalg.norm(d, axis=1)[:, None]
        return np.array(self.rod_forces_N()) @ u

    def energy_terms_J(self) -> dict:
        """The mechanical energy by part (J): motor and platform kinetic energy, strap,
        end-stop, gravity (its modelled share, zero at O's height) and passive-stiffness
        potential."""
        p = self._p
        ix, iy, iz = self._inertia
        wx, wy, wz = self._om
        lengths = self.geometric_lengths_m()
        strap = 0.0
        stops = 0.0
        for rod in range(4):
            x = self._x_min + p * self.actuators[rod].theta
            d = x - lengths[rod]
            if not (self._no_tension and d < 0.0):
                strap += 0.5 * self._k * d * d
            if x < self._x_min:
                stops += 0.5 * self._k_stop * (self._x_min - x) ** 2
            elif x > self._x_max:
                stops += 0.5 * self._k_stop * (x - self._x_max) ** 2
        r = self._r
        cx, cy, cz = self._com
        k0, k1, k2 = self._kmat
        return {
            "motor_kinetic": 0.5 * self._j * sum(act.w * act.w for act in self.actuators),
            "platform_kinetic": 0.5 * (ix * wx * wx + iy * wy * wy + iz * wz * wz),
            "strap": strap,
            "end_stops": stops,
            "gravity": self._weight * (r[6] * cx + r[7] * cy + r[8] * cz),
            "passive_stiffness": 0.5 * (k0 * (1.0 - r[0]) + k1 * (1.0 - r[4]) + k2 * (1.0 - r[8])),
        }

    def mechanical_energy_J(self) -> float:
        """Sum of `energy_terms_J`. Without input power it never grows, up to the bounded
        O(h omega) wobble of the semi-implicit Euler integrator."""
        return sum(self.energy_terms_J().values())

    def platform_truth(self) -> dict:
        """Platform extremes, sampled every `record_interval_us` of simulated time."""
        return {
            "min_posture_deg": tuple(math.degrees(v) for v in self._posture_min),
            "max_posture_deg": tuple(math.degrees(v) for v in self._posture_max),
            "peak_internal_force_N": self._peak_internal,
            "min_internal_force_N": self._min_internal,
            "peak_rate_rad_s": self._peak_rate,
        }

    def modal_frequencies_rad_s(self) -> np.ndarray:
        """Undamped linearised modes (rad/s) about the current posture, actuators free,
        no friction, springs at their current stretch (geometric stiffness left out)."""
        g = self.moment_map("body")  # 3x4
        p = self._p
        n = 7
        kmat = np.zeros((n, n))
        kk = self._k
        kmat[:4, :4] = kk * p * p * np.eye(4)
        kmat[:4, 4:] = -kk * p * g.T
        kmat[4:, :4] = -kk * p * g
        kmat[4:, 4:] = kk * g @ g.T
        kx, ky, kz = self.params.trunk.stiffness_Nm_per_rad
        kmat[4:, 4:] += np.diag((kx, ky, kz))
        # gravity: d M / d phi of the (1 - share) weight at c (body frame, small rotations)
        r = self.rotation_matrix()
        up_b = r.T @ np.array([0.0, 0.0, 1.0])
        c = np.array(self._com)
        kmat[4:, 4:] -= self._weight * (np.dot(c, up_b) * np.eye(3) - np.outer(up_b, c))
        mass = np.diag([self._j] * 4 + list(self._inertia))
        from scipy.linalg import eigh

        vals = eigh(kmat, mass, eigvals_only=True)
        return np.sqrt(np.abs(vals)) * np.sign(vals)

    # -- internals ------------------------------------------------------------------------------
    def _update_forces(self) -> None:
        cols, lengths = moment_arms_body(self._r, self.a_pts, self.b_pts)
        wx, wy, wz = self._om
        p = self._p
        for rod in range(4):
            m = cols[rod]
            x = self._x_min + p * self.actuators[rod].theta
            v = p * self.actuators[rod].w
            f = self._k * (x - lengths[rod]) + self._c * (v - (m[0] * wx + m[1] * wy + m[2] * wz))
            if self._no_tension and f < 0.0:
                f = 0.0
            self._force[rod] = f + self.actuators[rod].external_N
        self._forces_fresh = True

    def _record_platform(self) -> None:
        cols, _ = moment_arms_body(self._r, self.a_pts, self.b_pts)
        self._record(self._r, self._om, cols, self.rod_forces_N())

    def _record(self, r, om, cols, forces) -> None:
        post = posture_from_rotation(r)
        for axis in range(3):
            if post[axis] < self._posture_min[axis]:
                self._posture_min[axis] = post[axis]
            if post[axis] > self._posture_max[axis]:
                self._posture_max[axis] = post[axis]
        wx, wy, wz = om
        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        if rate > self._peak_rate:
            self._peak_rate = rate
        n = null_vector(cols)
        fint = n[0] * forces[0] + n[1] * forces[1] + n[2] * forces[2] + n[3] * forces[3]
        if fint > self._peak_internal:
            self._peak_internal = fint
        if fint < self._min_internal:
            self._min_internal = fint


def _posture_for_lengths(lengths_m, a, b) -> tuple[float, float, float]:
    """Forward kinematics for the initial posture: the least-squares fit of the four rod
    lengths (four lengths, three angles: they need not fit exactly), by Gauss-Newton from
    neutral to machine precision; numpy only, as scipy.optimize costs half a second of
    import, once per run."""
    from hostsim.twins.kinematics import ik, jacobian

    geom = (a, b)
    target = np.asarray(lengths_m, dtype=float)
    x = np.zeros(3)
    res = ik(x, geom) - target
    cost = float(res @ res)
    for _ in range(100):
        dx = np.linalg.lstsq(jacobian(x, geom), res, rcond=None)[0]
        for _halving in range(40):  # a step is taken only if it lowers the residual
            x_new = x - dx
            res_new = ik(x_new, geom) - target
            cost_new = float(res_new @ res_new)
            if cost_new < cost:
                break
            dx = 0.5 * dx
        else:
            break  # no step lowers it: a minimum, to rounding
        x, res, cost = x_new, res_new, cost_new
    return tuple(float(v) for v in x)


# -- the sub-step loop ------------------------------------------------------------------------
# Platform state and constants in locals; per rod, the geometry here and the actuator's own
# step (hostsim/plant/actuator.py). Forces come from the state at the start of the sub-step.


def _advance(plant: CoupledPlant, t_us: int) -> None:
    sqrt = math.sqrt
    rods = plant._rods
    p = plant._p
    x_min = plant._x_min
    k = plant._k
    c = plant._c
    no_tension = plant._no_tension
    ix, iy, iz = plant._inertia
    ix_inv = 1.0 / ix
    iy_inv = 1.0 / iy
    iz_inv = 1.0 / iz
    cdx, cdy, cdz = plant._damp
    k0, k1, k2 = plant._kmat
    weight = plant._weight
    cx, cy, cz = plant._com
    dist = plant.disturbance_Nm
    ext = plant.external_moment_Nm
    q0, q1, q2, q3 = plant._q
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = plant._r
    wx, wy, wz = plant._om
    max_sub = plant.max_substep_us
    now = plant.now_us
    record_every = plant.record_interval_us
    next_record = plant._next_record_us
    n_sub = 0
    cols = None
    forces = None
    while now < t_us:
        step_us = t_us - now
        if step_us > max_sub:
            step_us = max_sub
        h = step_us * 1e-6
        mx_sum = 0.0
        my_sum = 0.0
        mz_sum = 0.0
        record = record_every > 0 and now >= next_record
        if record:
            cols = []
            forces = []
        for ax, ay, az, bx, by, bz, act in rods:
            # geometry in the body frame, a = R^T A, d = B' - a, arm m = (a x B') / l: the
            # formula of rigid_body.moment_arms_body, inlined because this loop is the hot path
            abx = r00 * ax + r10 * ay + r20 * az
            aby = r01 * ax + r11 * ay + r21 * az
            abz = r02 * ax + r12 * ay + r22 * az
            dx = bx - abx
            dy = by - aby
            dz = bz - abz
            ln = sqrt(dx * dx + dy * dy + dz * dz)
            inv_l = 1.0 / ln
            mx = (aby * bz - abz * by) * inv_l
            my = (abz * bx - abx * bz) * inv_l
            mz = (abx * by - aby * bx) * inv_l
            # strap force, compression positive
            f = k * (x_min + p * act.theta - ln) + c * (p * act.w - (mx * wx + my * wy + mz * wz))
            if no_tension and f < 0.0:
                f = 0.0
            mx_sum += f * mx
            my_sum += f * my
            mz_sum += f * mz
            act.step(f, h)
            if record:
                cols.append((mx, my, mz))
                forces.append(f)
        if record:
            # platform extremes from the state at the start of this sub-step
            plant._record((r00, r01, r02, r10, r11, r12, r20, r21, r22), (wx, wy, wz), cols, forces)
            next_record = now + record_every
        # platform moments (body frame): rods (above), gravity, passive, disturbance
        fx = -weight * r20
        fy = -weight * r21
        fz = -weight * r22
        mx_sum += cy * fz - cz * fy - cdx * wx - 0.5 * (k2 * r21 - k1 * r12)
        my_sum += cz * fx - cx * fz - cdy * wy - 0.5 * (k0 * r02 - k2 * r20)
        mz_sum += cx * fy - cy * fx - cdz * wz - 0.5 * (k1 * r10 - k0 * r01)
        if dist is not None:
            ddx, ddy, ddz = dist(now * 1e-6)
            mx_sum += r00 * ddx + r10 * ddy + r20 * ddz
            my_sum += r01 * ddx + r11 * ddy + r21 * ddz
            mz_sum += r02 * ddx + r12 * ddy + r22 * ddz
        if ext is not None:
            ddx, ddy, ddz = ext
            mx_sum += r00 * ddx + r10 * ddy + r20 * ddz
            my_sum += r01 * ddx + r11 * ddy + r21 * ddz
            mz_sum += r02 * ddx + r12 * ddy + r22 * ddz
        # Euler's equations, then the orientation with the new rate (exact exponential)
        wx_new = wx + h * (mx_sum - (iz - iy) * wy * wz) * ix_inv
        wy_new = wy + h * (my_sum - (ix - iz) * wz * wx) * iy_inv
        wz = wz + h * (mz_sum - (iy - ix) * wx * wy) * iz_inv
        wx = wx_new
        wy = wy_new
        hh = 0.5 * h
        hsq = (wx * wx + wy * wy + wz * wz) * hh * hh  # half-angle squared
        if hsq < 1e-4:
            cs = 1.0 - hsq * (0.5 - hsq * (1.0 / 24.0))
            sc = hh * (1.0 - hsq * (1.0 / 6.0 - hsq * (1.0 / 120.0)))
        else:
            half = sqrt(hsq)
            cs = math.cos(half)
            sc = math.sin(half) * hh / half
        ex = sc * wx
        ey = sc * wy
        ez = sc * wz
        n0 = q0 * cs - q1 * ex - q2 * ey - q3 * ez
        n1 = q0 * ex + q1 * cs + q2 * ez - q3 * ey
        n2 = q0 * ey - q1 * ez + q2 * cs + q3 * ex
        n3 = q0 * ez + q1 * ey - q2 * ex + q3 * cs
        nrm = 1.0 / sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
        q0 = n0 * nrm
        q1 = n1 * nrm
        q2 = n2 * nrm
        q3 = n3 * nrm
        t1 = q1 + q1
        t2 = q2 + q2
        t3 = q3 + q3
        r00 = 1.0 - q2 * t2 - q3 * t3
        r01 = q1 * t2 - q0 * t3
        r02 = q1 * t3 + q0 * t2
        r10 = q1 * t2 + q0 * t3
        r11 = 1.0 - q1 * t1 - q3 * t3
        r12 = q2 * t3 - q0 * t1
        r20 = q1 * t3 - q0 * t2
        r21 = q2 * t3 + q0 * t1
        r22 = 1.0 - q1 * t1 - q2 * t2
        now += step_us
        n_sub += 1
    plant._q = (q0, q1, q2, q3)
    plant._r = (r00, r01, r02, r10, r11, r12, r20, r21, r22)
    plant._om = (wx, wy, wz)
    plant.now_us = now
    plant.substeps += n_sub
    plant._next_record_us = next_record
    # the loop's forces belong to the start of the last sub-step: the read-outs are
    # recomputed for the state now reached, on first use
    plant._forces_fresh = False
