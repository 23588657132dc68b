"""The supervisor's view of the wearer's trunk: posture from the rods, range of motion, fight.

Each cycle (`update`) turns the four measured rods into the trunk's posture by forward
kinematics on load-cell-corrected lengths: a rod under compression F (load cell, compression
positive) has shortened its strap by F / k_strap, so the trunk sits at l_i - F_i / k_strap
(DESIGN.md section 6: strap/rod compliance about 20 kN/m). Without that correction the
range-of-motion check would not see strap sag. The solver (firmware.kinematics.fk) is
warm-started from the last result and runs `fk_iterations` lightly damped Gauss-Newton
steps a cycle (default 1: within a 2 ms cycle the posture moves a few mrad at most, which
one step all but removes; measured against the converged solver over the healthy runs, see
the report of issue 9); a cold start, the first cycle of a run, solves to convergence. The
last result is always the next guess; only a singular result or an angle beyond +-pi
starts again from neutral (cold).

Two figures come out:
- residual_um: the largest |l_i(posture) - corrected l_i|. Four rods over-determine three
  angles, so lengths that no rigid posture fits (rods fighting each other, or a sensor
  that lies about one rod) leave a residual; the supervisor stops beyond its tolerance.
- rom_q30: the range-of-motion figure sum((angle_j / limit_j)^2) in Q30 (1.0 = 2^30), with
  the limit of the side the angle is on (flexion / extension, left / right). Each axis alone
  reaches 1.0 exactly at its own limit, so this one figure is the per-axis check and the
  combined one: the corners of the per-axis box are not allowed (at flexion 60, lateral 25,
  rotation 30 deg a rod would need 120 mm, below the 165 mm stroke), while every posture on
  the ellipsoid of the default limits needs rods of 193.7..314.8 mm (sampled over the
  surface with ik_um), inside the 167..333 mm hard stroke. `axis_over` names the axis that
  is beyond its own limit (-1 if none: then a stop is the combination).

Units: angles urad (alpha axial rotation about z, beta flexion + / extension -, gamma
lateral flexion about x), lengths um, force dN (0.1 N), stiffness N/m; Q30 for rom_q30,
saturated to int32.
"""

from firmware.int32 import div_round, sat32
from firmware.kinematics import (
    DEFAULT_MAX_ITER,
    MU_SHIFT_INIT,
    SINGULAR_RATIO_Q30,
    _evaluate,
    _solve_step,
    fk,
    singularity_ratio_q30,
)
from protocol import ids, units

N = ids.N_RODS
Q15 = 1 << 15
PI_URAD = 3141593
UM_DN_PER_N_M = 100000  # F[dN] / k[N/m] = F[N] / 10 / k[N/m] m = F[dN] * 100000 / k um


class PostureMonitor:
    """limits_urad: (axial, flexion, extension, lateral), each > 0; strap_N_m > 0."""

    def __init__(self, geom, limits_urad, strap_N_m, fk_iterations):
        self.geom = geom
        self.axial_urad, self.flexion_urad, self.extension_urad, self.lateral_urad = limits_urad
        self.strap_N_m = strap_N_m
        self.fk_iterations = fk_iterations
        self.lengths_um = [0] * N
        self.reset()

    def reset(self):
        """Forget the warm start (a run starts)."""
        self.posture_urad = (0, 0, 0)
        self.residual_um = 0
        self.rom_q30 = 0
        self.axis_over = -1
        self.valid = False

    def update(self, meas):
        """Posture, residual and range-of-motion figure from this cycle's measurements."""
        lengths = self.lengths_um
        k = self.strap_N_m
        for rod in range(N):
            sag_um = div_round(meas.force_dN[rod] * UM_DN_PER_N_M, k)
            lengths[rod] = units.inc_to_rod_length_um(meas.position_inc[rod]) - sag_um
        if not self.valid:
            # a cold start (no posture yet) solves to convergence once
            posture, _converged, singular, _it, residual = fk(
                lengths, self.posture_urad, self.geom, DEFAULT_MAX_ITER
            )
        else:
            posture, singular, residual = self._track(lengths)
        self.residual_um = sat32(residual)
        if singular or _beyond_pi(posture):
            self.posture_urad = (0, 0, 0)  # start again from neutral next cycle
            self.valid = False
        else:
            self.posture_urad = posture
            self.valid = True
        a, b, g = posture
        ra = _ratio_q15(a, self.axial_urad, self.axial_urad)
        rb = _ratio_q15(b, self.flexion_urad, self.extension_urad)
        rg = _ratio_q15(g, self.lateral_urad, self.lateral_urad)
        self.axis_over = -1
        for axis, r in ((0, ra), (1, rb), (2, rg)):
            if r > Q15 or r < -Q15:
                self.axis_over = axis
                break
        self.rom_q30 = sat32(ra * ra + rb * rb + rg * rg)
        return self.rom_q30

    def _track(self, lengths):
        """fk_iterations lightly damped Gauss-Newton steps from the last posture, one IK +
        Jacobian evaluation each (the full solver also evaluates every trial point, twice
        the cost); the residual is the one at the last evaluated point, so it includes at
        most one step's worth of motion (a few tens of um at the exercise's speeds)."""
        target = [length << 6 for length in lengths]
        theta = self.posture_urad
        for _ in range(self.fk_iterations):
            h, g, _cost, res_q6 = _evaluate(theta, target, self.geom)
            s1, s2, s3 = _solve_step(h, g, MU_SHIFT_INIT)
            theta = (sat32(theta[0] + s1), sat32(theta[1] + s2), sat32(theta[2] + s3))
        singular = singularity_ratio_q30(h) < SINGULAR_RATIO_Q30
        return theta, singular, (res_q6 + 32) >> 6


def _ratio_q15(angle_urad, positive_limit_urad, negative_limit_urad):
    """angle / limit of its side in Q15, saturated to +-2^16 (twice the limit) so that the
    sum of three squares stays below 2^33 before it is saturated."""
    limit = positive_limit_urad if angle_urad >= 0 else negative_limit_urad
    r = div_round(angle_urad * Q15, limit)
    if r > 2 * Q15:
        return 2 * Q15
    if r < -2 * Q15:
        return -2 * Q15
    return r


def _beyond_pi(posture):
    for angle in posture:
        if angle > PI_URAD or angle < -PI_URAD:
            return True
    return False
