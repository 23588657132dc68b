"""Rod references from a posture-space motion: one trajectory for all four rods, integers only.

`PostureTrajectory` has the interface of firmware.trajectory.RodTrajectory, for the four
rods at once: ``start(now_us, rod_positions_um)`` and ``evaluate(now_us) -> (pos_um,
vel_um_s, acc_um_s2)``, each a 4-tuple of ints. It drives any posture motion with the
interface of firmware.rehab_motion.RehabMotion (``evaluate(t_us, start_urad)`` and
``ramp_q28(t_us)``) through the inverse kinematics, so the four references always belong
to one rigid posture: four rods driving three degrees of freedom squeeze the wearer when
their references disagree.

Start. The motion starts from the posture the rods are in: forward kinematics of the
measured lengths (firmware.kinematics.fk, from neutral or a given guess), not from neutral.
Starting from neutral would either step the references at enable or need a rod-space blend
of a possibly large offset, which is not a rigid motion (the rods would fight during it).
What forward kinematics cannot explain, the residual e_i = l_i(measured) - l_i(IK(theta0)),
a few um from whole-um measurements (more if the rods disagree or FK did not converge), is
blended out in rod space with the motion's own C2 ramp: ref_i = IK_i(theta(t)) + (1 - r(t)) e_i.
So at start the references equal the measured lengths exactly, with zero velocity and
acceleration, as RodTrajectory's do. `start_converged` and `start_residual_um` tell the
supervisor whether to trust the start posture.

Rod velocity and acceleration (analytic). With p_i = R B_i', d_i = p_i - A_i, l_i = |d_i|,
the spatial angular velocity w = alpha' z + beta' a_beta + gamma' a_gamma (a_beta = Rz(alpha) y,
a_gamma = R x, the axes of firmware.kinematics' Jacobian J) and c_i = (A_i x p_i) / l_i:

    l_i'  = J_i theta' = w . c_i
    l_i'' = J_i theta'' + [|w|^2 (p_i . A_i) - (w . p_i)(w . A_i) + v . (A_i x p_i) - l_i'^2] / l_i
            (the second term is dJ_i/dt theta'), with
    v = alpha' beta' (z x a_beta) + gamma' (alpha' z + beta' a_beta) x a_gamma,

the velocity-product part of the angular acceleration. Derivation: l l'' = |d'|^2 + d . d''
- l'^2, d' = w x p, d'' = w' x p + w x (w x p), and |w x p|^2 + d . (w x (w x p)) =
|w|^2 (p . A) - (w . p)(w . A) since p - d = A. Checked against finite differences of the
float IK (tests/firmware/test_rehab_motion.py).

Formats and units
-----------------
posture ``*_urad``, rates ``*_urad_s``, accelerations ``*_urad_s2`` (alpha, beta, gamma);
rod lengths ``*_um``, velocities ``*_um_s``, accelerations ``*_um_s2`` (rods 1..4), rounded
half up from the internal ``*_q6`` (1/64 um, um/s, um/s^2; +-33 m, m/s, m/s^2 in int32).
Inside rod_motion_q: angular velocity ``w`` and the velocity-product vector ``v`` in rad/s
and rad/s^2 Q20 (urad/s x round(2^46/1e6) = 70368744 >> 26, 2.5e-9 relative error);
|w|^2 rad^2/s^2 Q20; p . A and A x p in um^2/1024; w . p and w . A in um/s Q5; the bracket
in um^2/s^2 Q10; rotation and axes Q30; the Jacobian as ik_jacobian's jac_q4.

Error against the float model (hostsim.twins.rehab_motion.rod_motion_ref, for the same
integer posture, rates and accelerations; tests/firmware/test_rehab_motion.py), with
S1 = sum |theta'| in rad/s and S2 = sum |theta''| in rad/s^2:
- lengths <= 0.05 um in Q6 (ik_jacobian), <= 0.6 um once rounded to the um;
- velocity <= 0.05 + 0.15 S1 um/s (the Jacobian's 1/8 um/rad), before rounding;
- acceleration <= 0.25 + 0.15 S2 + 1.5 S1^2 um/s^2 before rounding (the floor: the
  resolution of |w|^2 and v, 1e-6 rad^2/s^2, times |A| |p| / l ~ 4e4 um).
On both presets over the ramp and two periods, the rounded references from the firmware's
own posture are within 0.6 um, 0.6 um/s and 0.7 um/s^2 of the float model; the whole
trajectory, start and FK included, within 1 um, 0.7 um/s, 0.8 um/s^2 of the float twin.

Scaling and overflow
--------------------
Geometry coordinates are limited to 2^19 um here (checked at construction), so |p|, |A| <
2^19.8 um; posture rates are limited to 2^21 urad/s and accelerations to 2^24 urad/s^2
(firmware.rehab_motion guarantees it for its motions; another motion must too). Then
|w| < 2^21.9 and |v| < 2^23.4 (Q20), |w|^2 < 2^23.8, p . A and A x p < 2^29.6 (um^2/1024),
w . p < 2^26.7 (Q5), |l'| <= |w| |p| < 2^27.9 (Q6), each product of the bracket < 2^54 and
their sum < 2^56 (Q10); J theta' < 2^45 and J theta'' < 2^48 (jac_q4 x urad, then x 4);
the start residual is clamped to +-2^24 in Q6 (262 mm), so its ramp products are < 2^55.
Every stored value fits int32 (the rod acceleration is saturated: a rod shorter than the
geometry allows could make the bracket over l exceed it), every product is a 64-bit
intermediate, rounded half up ((x + 2^(n-1)) >> n) or by int32.div_round (half away from
zero).
"""

from firmware.fxmath import sin_cos_q30
from firmware.geometry import DEFAULT_GEOMETRY
from firmware.int32 import clamp, div_round, sat32
from firmware.kinematics import fk, ik_jacobian, ik_um, rotation_q30
from firmware.rehab_motion import HALF_PI_URAD, ONE_Q28
from firmware.timebase import ticks_diff

MAX_COORD_UM = 1 << 19
OFFSET_MAX_Q6 = 1 << 24  # start residual clamp, 262 mm
_URAD_TO_Q20_Q26 = 70368744  # round(2^46 / 1e6): urad/s x this >> 26 = rad/s Q20
_H30 = 1 << 29
_H28 = 1 << 27
_H26 = 1 << 25
_H20 = 1 << 19
_H15 = 1 << 14


def check_geometry(geom):
    """Raise ValueError unless every joint coordinate is within +-2^19 um (524 mm)."""
    for rod in geom.rods:
        for c in rod:
            if c > MAX_COORD_UM or c < -MAX_COORD_UM:
                raise ValueError("posture trajectory needs joint coordinates within +-2^19 um")


def rod_motion_q(posture_urad, rates_urad_s, acc_urad_s2, geom=DEFAULT_GEOMETRY):
    """Rod lengths, velocities and accelerations for a posture and its derivatives.

    Returns (lengths_q6, vel_q6, acc_q6): 4-tuples in um Q6, um/s Q6 and um/s^2 Q6 (ranges
    +-33 m, m/s, m/s^2).
    Rates within +-2^21 urad/s and accelerations within +-2^24 urad/s^2 per angle; geometry
    within +-2^19 um (check_geometry).
    """
    al, be, ga = posture_urad
    lengths, jac = ik_jacobian(al, be, ga, geom)
    sa, ca = sin_cos_q30(al)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_q30(al, be, ga)
    ra_us, rb_us, rg_us = rates_urad_s
    aa, ab, ag = acc_urad_s2
    # posture rates in rad/s Q20
    ra = (ra_us * _URAD_TO_Q20_Q26 + _H26) >> 26
    rb = (rb_us * _URAD_TO_Q20_Q26 + _H26) >> 26
    rg = (rg_us * _URAD_TO_Q20_Q26 + _H26) >> 26
    # u = alpha' z + beta' a_beta, w = u + gamma' a_gamma (rad/s Q20)
    ux = (-rb * sa + _H30) >> 30
    uy = (rb * ca + _H30) >> 30
    uz = ra
    wx = ux + ((rg * r00 + _H30) >> 30)
    wy = uy + ((rg * r10 + _H30) >> 30)
    wz = uz + ((rg * r20 + _H30) >> 30)
    w2 = (wx * wx + wy * wy + wz * wz + _H20) >> 20  # |w|^2, rad^2/s^2 Q20
    # v = alpha' beta' (z x a_beta) + gamma' (u x a_gamma), z x a_beta = (-ca, -sa, 0); Q20
    ab_q20 = (ra * rb + _H20) >> 20
    kx = (uy * r20 - uz * r10 + _H30) >> 30
    ky = (uz * r00 - ux * r20 + _H30) >> 30
    kz = (ux * r10 - uy * r00 + _H30) >> 30
    vx = ((-ab_q20 * ca + _H30) >> 30) + ((rg * kx + _H20) >> 20)
    vy = ((-ab_q20 * sa + _H30) >> 30) + ((rg * ky + _H20) >> 20)
    vz = (rg * kz + _H20) >> 20
    vel = []
    acc = []
    for k, rod in enumerate(geom.rods):
        ax, ay, az, bx, by, bz = rod
        i = 3 * k  # the rod's row of jac
        px = (r00 * bx + r01 * by + r02 * bz + _H30) >> 30  # R B' in um
        py = (r10 * bx + r11 * by + r12 * bz + _H30) >> 30
        pz = (r20 * bx + r21 * by + r22 * bz + _H30) >> 30
        pa = (px * ax + py * ay + pz * az + 512) >> 10  # p . A, um^2 / 1024
        wp = (wx * px + wy * py + wz * pz + _H15) >> 15  # w . p, um/s Q5
        wa = (wx * ax + wy * ay + wz * az + _H15) >> 15  # w . A, um/s Q5
        cx = (ay * pz - az * py + 512) >> 10  # A x p, um^2 / 1024
        cy = (az * px - ax * pz + 512) >> 10
        cz = (ax * py - ay * px + 512) >> 10
        j0 = jac[i]
        j1 = jac[i + 1]
        j2 = jac[i + 2]
        # J theta' and J theta'' in (um/s, um/s^2) x 16e6
        v_q6 = div_round((j0 * ra_us + j1 * rb_us + j2 * rg_us) << 2, 1000000)
        jacc_q6 = div_round((j0 * aa + j1 * ab + j2 * ag) << 2, 1000000)
        # l times the velocity-product part of l'', um^2/s^2 Q10 (< 2^56)
        num_q10 = w2 * pa - wp * wa + vx * cx + vy * cy + vz * cz - ((v_q6 * v_q6 + 2) >> 2)
        l_um = (lengths[k] + 32) >> 6
        vel.append(v_q6)
        acc.append(sat32(jacc_q6 + div_round(num_q10, l_um << 4)))
    return lengths, tuple(vel), tuple(acc)


def rod_references_um(posture_urad, rates_urad_s, acc_urad_s2, geom=DEFAULT_GEOMETRY):
    """rod_motion_q rounded half up to (pos_um, vel_um_s, acc_um_s2) 4-tuples."""
    lq, vq, aq = rod_motion_q(posture_urad, rates_urad_s, acc_urad_s2, geom)
    return (
        tuple((x + 32) >> 6 for x in lq),
        tuple((x + 32) >> 6 for x in vq),
        tuple((x + 32) >> 6 for x in aq),
    )


class PostureTrajectory:
    """Four rod references from one posture motion (interface of RodTrajectory, 4 rods).

    motion: a firmware.rehab_motion.RehabMotion (or anything with evaluate(t_us, start_urad)
    and ramp_q28(t_us)); geom: the mechanism (coordinates within +-2^19 um).
    After each evaluate(): posture_urad, rates_urad_s, acc_urad_s2 hold the posture
    reference (3-tuples, alpha/beta/gamma) and ref_um the rod references, for telemetry and
    the supervisor. After start(): start_posture_urad, start_converged, start_singular,
    start_residual_um (forward kinematics of the measured rods) and start_offset_um (what
    the rod-space blend removes).
    """

    def __init__(self, motion, geom=DEFAULT_GEOMETRY):
        check_geometry(geom)
        self.motion = motion
        self.geom = geom
        self.started = False
        self.t0_us = 0
        self.start_posture_urad = (0, 0, 0)
        self.start_converged = False
        self.start_singular = False
        self.start_residual_um = 0
        self._offset_q6 = (0, 0, 0, 0)
        self.start_offset_um = (0, 0, 0, 0)
        self.posture_urad = (0, 0, 0)
        self.rates_urad_s = (0, 0, 0)
        self.acc_urad_s2 = (0, 0, 0)
        self.ref_um = ik_um(0, 0, 0, geom)

    def start(self, now_us, rod_positions_um, guess_urad=(0, 0, 0)):
        """Start the motion at now_us from the measured rod lengths (um, four ints).

        The start posture is fk(rod_positions_um, guess_urad), clamped to +-pi/2 per angle;
        its residual is blended out over the motion's ramp (see the module docstring).
        """
        posture, converged, singular, _it, residual_um = fk(rod_positions_um, guess_urad, self.geom)
        lo = -HALF_PI_URAD
        hi = HALF_PI_URAD
        th0 = (clamp(posture[0], lo, hi), clamp(posture[1], lo, hi), clamp(posture[2], lo, hi))
        lengths_q6, _ = ik_jacobian(th0[0], th0[1], th0[2], self.geom)
        off = []
        for i in range(4):
            off.append(
                clamp((rod_positions_um[i] << 6) - lengths_q6[i], -OFFSET_MAX_Q6, OFFSET_MAX_Q6)
            )
        self._offset_q6 = tuple(off)
        self.start_offset_um = tuple((x + 32) >> 6 for x in off)
        self.start_posture_urad = th0
        self.start_converged = converged
        self.start_singular = singular
        self.start_residual_um = residual_um
        self.t0_us = now_us
        self.started = True
        self.posture_urad = th0
        self.rates_urad_s = (0, 0, 0)
        self.acc_urad_s2 = (0, 0, 0)
        self.ref_um = tuple(rod_positions_um[i] for i in range(4))

    def evaluate(self, now_us):
        """(pos_um, vel_um_s, acc_um_s2) at now_us: three 4-tuples of ints (rods 1..4).

        Before start() the references hold the neutral posture at rest.
        """
        if not self.started:
            return self.ref_um, (0, 0, 0, 0), (0, 0, 0, 0)
        t_us = ticks_diff(now_us, self.t0_us)  # stamps of the wrapping timebase
        if t_us < 0:
            t_us = 0
        posture, rates, accs = self.motion.evaluate(t_us, self.start_posture_urad)
        self.posture_urad = posture
        self.rates_urad_s = rates
        self.acc_urad_s2 = accs
        lq, vq, aq = rod_motion_q(posture, rates, accs, self.geom)
        r, rd, rdd = self.motion.ramp_q28(t_us)
        if r < ONE_Q28:
            rest = ONE_Q28 - r
            pos = []
            vel = []
            acc = []
            for i in range(4):
                e = self._offset_q6[i]
                pos.append((lq[i] + ((e * rest + _H28) >> 28) + 32) >> 6)
                vel.append((vq[i] - ((e * rd + _H28) >> 28) + 32) >> 6)
                acc.append((aq[i] - ((e * rdd + _H28) >> 28) + 32) >> 6)
            pos = tuple(pos)
            vel = tuple(vel)
            acc = tuple(acc)
        else:
            pos = ((lq[0] + 32) >> 6, (lq[1] + 32) >> 6, (lq[2] + 32) >> 6, (lq[3] + 32) >> 6)
            vel = ((vq[0] + 32) >> 6, (vq[1] + 32) >> 6, (vq[2] + 32) >> 6, (vq[3] + 32) >> 6)
            acc = ((aq[0] + 32) >> 6, (aq[1] + 32) >> 6, (aq[2] + 32) >> 6, (aq[3] + 32) >> 6)
        self.ref_um = pos
        return pos, vel, acc


class PostureMotion:
    """Reference description for the controller (immutable): a posture motion through the
    kinematics; `new()` gives the stateful PostureTrajectory the controller steps."""

    def __init__(self, motion, geom=DEFAULT_GEOMETRY):
        check_geometry(geom)
        self.motion = motion
        self.geom = geom

    def new(self):
        return PostureTrajectory(self.motion, self.geom)
