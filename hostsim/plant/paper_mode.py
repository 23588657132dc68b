"""The paper's simpler plant: independent motors loaded by inverse dynamics (eqs 20-34).

Under the paper's assumptions the waist follows a given posture trajectory exactly; the
rod forces needed for it come from Newton-Euler about O and the minimum-norm non-negative
distribution over the four rods; each motor then feels its rod's force as a load torque,
independently of what the other motors do. This reproduces Figures 9-11 under the paper's
own model (exohil's default plant is hostsim/plant/coupled.py, where the forces emerge).

Newton-Euler about the fixed point O (the paper's eq 20, moment part), fixed frame:

    sum_i T_i m_i = W,   m_i = (A_i x P_i) / l_i,   P_i = R B_i',   l_i = |P_i - A_i|
    W = R [I w_b' + w_b x (I w_b) + C w_b - M_k(R) - c x f_b] - M_d

T_i is the push of rod i on the trunk (compression positive, T >= 0 means the rods only
push), m_i the moment about O of a unit push along the rod (column i of the moment map
G), w_b the body angular velocity, I the body inertia about O, C the passive damping,
M_k the passive stiffness moment and f_b = -(1 - muscle_share) m g R^T e_z the modelled
gravity at the centre of mass c (the same TrunkParams as the coupled plant; see there).
The paper writes D2 T = W2 with D2 = [P_i x U_i], U_i = -(P_i - A_i) / l_i: D2 = -G and
W2 = -W, the same equation. Its eq 20 takes M_r = n_i theta_i ("damping" proportional to
the angles, as printed); this module uses rate damping, C w_b, and a separate stiffness.
Because the inertias are about O, the inertial force of the centre of mass enters only
the force balance (the unmeasured joint reaction f_N), which the paper drops too.

Euler rates, rotation and moment map: hostsim/rigid_body.py (w = E(theta) theta').

Force distribution (eqs 28-31): min ||T||_2 s.t. G T = W, T >= 0. Every solution of
G T = W is T = T_p + N z with T_p = G^+ W (the pseudo-inverse solution, orthogonal to
the null space) and N an orthonormal null-space basis, so ||T||^2 = ||T_p||^2 + ||z||^2 and
the problem is the least-distance programme min ||z|| s.t. N z >= -T_p, solved exactly by
Lawson and Hanson's reduction to non-negative least squares (Solving Least Squares
Problems, 1974, ch. 23): u = nnls([N^T; -T_p^T], e_last), r = E u - e_last,
z = -r[:k] / r[k] (no solution if r = 0). The equality holds by construction (to
rounding). When T_p >= 0 the answer is T_p itself.

A property of this mechanism worth knowing: its four moment columns sum to zero at the
neutral posture and the null vector stays strictly positive over the whole lumbar range of
motion, so T_p (orthogonal to a positive vector) always has a negative entry there: the
min-norm non-negative distribution always leaves at least one rod unloaded (T has kinks
where rods leave or join the support). Only at postures outside the lumbar norms (part of
the paper's motion 73) does the null vector change sign, and there some moments cannot be
made by pushing alone (`ForceDistribution.feasible` is False; the returned T is then the
non-negative least-squares fit).

`PaperModePlant` implements hostsim.plant.protocol.Plant; each rod is the paper's eq 32
with this repo's actuator model (hostsim/plant/actuator.py: motor, friction, screw, end stops;
rotor inertia only: the trunk's inertia is in T), loaded by T_i(t) of the trajectory. T is
sampled every `load_sample_us` and interpolated linearly (one solve per sample, not per sub-step).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from firmware.geometry import DEFAULT_GEOMETRY, Geometry
from hostsim.plant.actuator import ActuatorReadouts, build_actuators
from hostsim.plant.params import RodParams, TrunkParams
from hostsim.rigid_body import (
    angular_acceleration,
    angular_velocity,
    cross,
    euler_rate_matrix,
    geometry_m,
    moment_map_world,
    rotation,
    rotation_rows,
)

__all__ = [  # the rigid-body helpers are re-exported: callers import them from here too
    "ForceDistribution",
    "PaperModePlant",
    "RehabMotion",
    "angular_acceleration",
    "angular_velocity",
    "distribution",
    "euler_rate_matrix",
    "force_history",
    "min_norm_nonneg",
    "moment_map",
    "required_moment",
    "rod_forces",
]

Trajectory = Callable[[float], tuple]  # t_s -> (posture, rates, accels), each 3 floats


def moment_map(posture, geometry: Geometry | tuple = DEFAULT_GEOMETRY) -> np.ndarray:
    """G (3x4, fixed frame): moment about O per newton of push along each rod."""
    a_pts, b_pts = _geometry(geometry)
    return moment_map_world(rotation_rows(*posture), a_pts, b_pts)


_GEOMETRY_CACHE: dict = {}


def _geometry(geometry):
    if isinstance(geometry, Geometry):
        key = (geometry.a_um, geometry.b_um)
        hit = _GEOMETRY_CACHE.get(key)
        if hit is None:
            hit = _GEOMETRY_CACHE[key] = geometry_m(geometry)
        return hit
    return geometry_m(geometry)


def required_moment(
    posture,
    rates,
    accels,
    trunk: TrunkParams | None = None,
    disturbance_Nm: Sequence[float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """W (fixed frame, N m): the moment about O the rods must supply, G T = W."""
    tr = trunk or TrunkParams()
    r = rotation(*posture)
    rt = r.T
    om_b = (rt @ angular_velocity(posture, rates)).tolist()
    dom_b = (rt @ angular_acceleration(posture, rates, accels)).tolist()
    ix, iy, iz = (float(v) for v in tr.inertia_kg_m2)
    cx, cy, cz = (float(v) for v in tr.damping_Nm_s_per_rad)
    h = (ix * om_b[0], iy * om_b[1], iz * om_b[2])
    gyro = cross(om_b, h)
    kx, ky, kz = (float(v) for v in tr.stiffness_Nm_per_rad)
    ks = kx + ky + kz
    k0, k1, k2 = ks - 2 * kx, ks - 2 * ky, ks - 2 * kz
    q = r.tolist()
    m_stiff = (
        -0.5 * (k2 * q[2][1] - k1 * q[1][2]),
        -0.5 * (k0 * q[0][2] - k2 * q[2][0]),
        -0.5 * (k1 * q[1][0] - k0 * q[0][1]),
    )
    wt = tr.gravity_weight_N
    f_b = (-wt * q[2][0], -wt * q[2][1], -wt * q[2][2])  # R^T e_z is the third row of R
    m_grav = cross(tr.com_m, f_b)
    m_b = np.array(
        [
            ix * dom_b[0] + gyro[0] + cx * om_b[0] - m_stiff[0] - m_grav[0],
            iy * dom_b[1] + gyro[1] + cy * om_b[1] - m_stiff[1] - m_grav[1],
            iz * dom_b[2] + gyro[2] + cz * om_b[2] - m_stiff[2] - m_grav[2],
        ]
    )
    return r @ m_b - np.asarray(disturbance_Nm, dtype=float)


@dataclass(frozen=True)
class ForceDistribution:
    forces_N: np.ndarray  # T, shape (n,), T >= 0
    feasible: bool  # G T = W is met with T >= 0
    residual: float  # ||G T - W||
    pinv_N: np.ndarray  # the pseudo-inverse solution G^+ W (may be negative)


def min_norm_nonneg(d, w, rtol: float = 1e-9) -> ForceDistribution:
    """min ||T||_2 s.t. d T = w, T >= 0 (module docstring: null space + LDP via NNLS).

    rtol: relative tolerance for rank, for feasibility (residual <= rtol (|w| + |d||T|))
    and for clipping rounding-level negatives to zero.
    """
    from scipy.optimize import nnls  # here: scipy.optimize takes ~0.5 s to import

    d = np.asarray(d, dtype=float)
    w = np.asarray(w, dtype=float)
    n = d.shape[1]
    u, s, vt = np.linalg.svd(d)
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0.0 else 0
    if rank:
        t_p = vt[:rank].T @ ((u[:, :rank].T @ w) / s[:rank])
    else:
        t_p = np.zeros(n)
    null = vt[rank:].T  # n x k orthonormal
    k = null.shape[1]
    scale = float(np.abs(t_p).max()) if n else 0.0
    if scale == 0.0:
        scale = 1.0
    # rounding-level entries are zeros: a -1e-300 must not read as a pull that the null
    # space has to cancel (a rod outside the null space would make the LDP infeasible)
    t_p = np.where(np.abs(t_p) <= rtol * scale, 0.0, t_p)
    if float(t_p.min()) >= 0.0 or k == 0:
        t = t_p.copy()
    else:
        # a rod the null space cannot move (rounding-level row of N) with T_p >= 0 is a
        # constraint 0 >= -T_p that always holds: left in, its near-zero column makes NNLS
        # put a huge weight on it and return garbage, so it is dropped
        movable = (np.abs(null).max(axis=1) > rtol) | (t_p < 0.0)
        g = null[movable]
        e = np.vstack([g.T, -(t_p[movable] / scale)[None, :]])  # [G^T; h^T], G = N, h = -T_p
        f = np.zeros(k + 1)
        f[-1] = 1.0
        sol, _ = nnls(e, f)
        r = e @ sol - f
        if abs(r[-1]) > 1e-12:
            z = -r[:k] / r[-1] * scale
            t = t_p + null @ z
        else:
            t = None  # incompatible constraints
    d_norm = float(s[0]) if s.size else 0.0
    if t is not None:
        tol = rtol * max(scale, float(np.abs(t).max()))
        if float(t.min()) >= -tol:
            t = np.where(t < tol, 0.0, t)  # rods at the bound are exactly unloaded
        else:
            t = None
    if t is None:
        t, _ = nnls(d, w)
    residual = float(np.linalg.norm(d @ t - w))
    feasible = residual <= rtol * (float(np.linalg.norm(w)) + d_norm * float(np.linalg.norm(t)))
    feasible = feasible or residual <= 1e-12
    return ForceDistribution(t, bool(feasible), residual, t_p)


def rod_forces(
    posture,
    rates,
    accels,
    trunk: TrunkParams | None = None,
    geometry: Geometry | tuple = DEFAULT_GEOMETRY,
    disturbance_Nm: Sequence[float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """T[4] (N, compression positive, T >= 0): the paper's distribution at this state."""
    return distribution(posture, rates, accels, trunk, geometry, disturbance_Nm).forces_N


def distribution(
    posture,
    rates,
    accels,
    trunk: TrunkParams | None = None,
    geometry: Geometry | tuple = DEFAULT_GEOMETRY,
    disturbance_Nm: Sequence[float] = (0.0, 0.0, 0.0),
) -> ForceDistribution:
    """Like rod_forces, with the feasibility flag, residual and pseudo-inverse solution."""
    w = required_moment(posture, rates, accels, trunk, disturbance_Nm)
    return min_norm_nonneg(moment_map(posture, geometry), w)


@dataclass(frozen=True)
class RehabMotion:
    """The paper's rehabilitation motions (eqs 70-72) combined as in its eq 73.

    gamma = lateral sin(w t + phi_x); beta = flexion sin(w t + phi_y) while that sine is
    >= 0 and extension sin(w t + phi_y) otherwise; alpha = rotation sin(w t + phi_z);
    w = 2 pi / period. Defaults: motion (73) as printed (flexion 100 deg, extension 30,
    lateral 40, rotation 30, period 20 s). Calling it gives (posture, rates, accels).
    """

    flexion_rad: float = 5 * math.pi / 9
    extension_rad: float = math.pi / 6
    lateral_rad: float = 2 * math.pi / 9
    rotation_rad: float = math.pi / 6
    period_s: float = 20.0
    phase_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (phi_z, phi_y, phi_x)

    @classmethod
    def lumbar_norms(cls) -> RehabMotion:
        """Motion (73) scaled to the lumbar norms of DESIGN.md: flexion 60, extension 25,
        lateral flexion 25, axial rotation 30 deg."""
        d = math.radians
        return cls(flexion_rad=d(60), extension_rad=d(25), lateral_rad=d(25), rotation_rad=d(30))

    def __call__(self, t_s: float) -> tuple[tuple, tuple, tuple]:
        w = 2 * math.pi / self.period_s
        pz, py, px = self.phase_rad
        sz, cz = math.sin(w * t_s + pz), math.cos(w * t_s + pz)
        sy, cy = math.sin(w * t_s + py), math.cos(w * t_s + py)
        sx, cx = math.sin(w * t_s + px), math.cos(w * t_s + px)
        ay = self.flexion_rad if sy >= 0.0 else self.extension_rad
        az = self.rotation_rad
        ax = self.lateral_rad
        posture = (az * sz, ay * sy, ax * sx)
        rates = (az * w * cz, ay * w * cy, ax * w * cx)
        accels = (-az * w * w * sz, -ay * w * w * sy, -ax * w * w * sx)
        return posture, rates, accels


def force_history(
    trajectory: Trajectory,
    times_s: Sequence[float],
    trunk: TrunkParams | None = None,
    geometry: Geometry | tuple = DEFAULT_GEOMETRY,
) -> tuple[np.ndarray, np.ndarray]:
    """(T of shape (len(times), 4), feasible flags) along a trajectory (Figure 10)."""
    forces = np.zeros((len(times_s), 4))
    ok = np.zeros(len(times_s), dtype=bool)
    for n, t in enumerate(times_s):
        dist = distribution(*trajectory(float(t)), trunk, geometry)
        forces[n] = dist.forces_N
        ok[n] = dist.feasible
    return forces, ok


class PaperModePlant(ActuatorReadouts):
    """Four independent rods loaded by the inverse-dynamics forces of a posture trajectory.

    Implements hostsim.plant.protocol.Plant (and posture_rad). `trajectory(t_s)` gives
    (posture, rates, accels); initial actuator lengths default to the inverse kinematics of
    the trajectory at t = 0. `rod_force_N` is the load T_i at the current time.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        params: RodParams | None = None,
        initial_lengths_m: Sequence[float] | None = None,
        max_substep_us: int = 100,
        *,
        trunk: TrunkParams | None = None,
        geometry: Geometry | tuple = DEFAULT_GEOMETRY,
        back_efficiency: float | None = None,
        load_sample_us: int = 1000,
        shaft_friction: Sequence | Callable[[int], object] | None = None,
    ):
        if max_substep_us < 1 or load_sample_us < 1:
            raise ValueError("sub-step and load sample interval must be at least 1 us")
        self.trajectory = trajectory
        self.params = params or RodParams()
        self.trunk = trunk or TrunkParams()
        self.geometry = geometry
        rp = self.params
        if initial_lengths_m is None:
            posture0 = trajectory(0.0)[0]
            a_pts, b_pts = geometry_m(geometry)
            pts = np.array(b_pts) @ rotation(*posture0).T
            initial_lengths_m = [float(v) for v in np.linalg.norm(pts - np.array(a_pts), axis=1)]
        if len(initial_lengths_m) != 4:
            raise ValueError("need one initial length per rod")
        self.actuators = build_actuators(
            rp, initial_lengths_m, back_efficiency=back_efficiency, shaft_friction=shaft_friction
        )
        self.max_substep_us = max_substep_us
        self.load_sample_us = load_sample_us
        self.now_us = 0
        self.substeps = 0
        self.infeasible_samples = 0
        self._k: int | None = None
        self._t0 = np.zeros(4)
        self._t1 = np.zeros(4)
        self._load = self.load_forces_N(0)

    def _sample(self, k: int) -> np.ndarray:
        dist = distribution(
            *self.trajectory(k * self.load_sample_us * 1e-6), self.trunk, self.geometry
        )
        if not dist.feasible:
            self.infeasible_samples += 1
        return dist.forces_N

    def load_forces_N(self, t_us: int) -> list[float]:
        """T(t) interpolated between samples; t must not go back past the current sample."""
        k, rem = divmod(t_us, self.load_sample_us)
        if k != self._k:
            if self._k is not None and k == self._k + 1:
                self._t0 = self._t1
            else:
                self._t0 = self._sample(k)
            self._t1 = self._sample(k + 1)
            self._k = k
        frac = rem / self.load_sample_us
        t0 = self._t0
        t1 = self._t1
        return [float(t0[i] + (t1[i] - t0[i]) * frac) for i in range(4)]

    # -- drive-facing interface (the rest in ActuatorReadouts) ---------------------------------
    def advance_to(self, t_us: int) -> None:
        """Integrate up to t_us (no-op if already there); never goes back in time."""
        acts = self.actuators
        while self.now_us < t_us:
            step_us = min(self.max_substep_us, t_us - self.now_us)
            h = step_us * 1e-6
            load = self.load_forces_N(self.now_us)
            self._load = load
            for act, f in zip(acts, load, strict=True):
                act.step(f, h)
            self.now_us += step_us
            self.substeps += 1
        self._load = self.load_forces_N(self.now_us)

    # -- read-outs ----------------------------------------------------------------------------
    def rod_force_N(self, rod: int) -> float:
        return self._load[rod] + self.actuators[rod].external_N

    def posture_rad(self) -> tuple[float, float, float]:
        """The trajectory's posture at the current time (the paper's waist follows it)."""
        return tuple(float(v) for v in self.trajectory(self.now_us * 1e-6)[0])
