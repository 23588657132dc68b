"""Float twin (oracle) of firmware/backstepping.py: the same law and discretisation in floats.

Host-only. Takes the float gains (hostsim/tuning_backstepping.py BacksteppingGains) that the
firmware's integer configuration is rounded from, and the same inputs per cycle (position,
velocity estimate, load-cell force, fresh flag, references, bias). Everything the firmware
does is here in the same order (torque from the previous cycle's estimates, then the
observer's backward Euler step, phi and the adaptive laws by explicit Euler, each estimate
clipped to its bounds, all of it frozen while saturated or stale), without the integer
rounding; math.exp gives g(w) exactly. The firmware's only intentional differences are its
representation (Q formats, rounding, the clamp of w at 2^22 inc/s and of (w / ws)^2 at 25,
of e2 at 2^24 inc/s for the laws), whose effect the oracle test bounds.

Units: the rod's (inc, inc/s, inc/s^2, pm, dN, s); see the firmware module's docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

W_MAX_INC_S = float(1 << 22)
E2_MAX_INC_S = float(1 << 24)


def friction_terms(g, w):
    """(a dt, a dt / (1 + a dt), S, sigma1' w) of the LuGre model at speed w (gains g)."""
    wa = min(abs(w), W_MAX_INC_S)
    x = min(wa, 5.0 * g.ws) / g.ws
    level = g.fc + (g.fs - g.fc) * math.exp(-x * x)
    adt = g.sigma0 * g.dt_s * wa / level
    frac = adt / (1.0 + adt)
    s = g.sigma0 - g.sigma1 / g.dt_s * frac
    s1w = g.sigma1 * w * (1.0 - frac)
    return adt, frac, s, s1w


def _clip(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


@dataclass
class RodState:
    phi: float = 0.0  # inc s
    z: float = 0.0  # inc
    mu: float = 1.0
    v: float = 1.0
    d: float = 0.0  # pm
    e2: float = 0.0  # inc/s
    saturated: bool = False


@dataclass
class BacksteppingTwin:
    gains: object
    rods: list = field(default_factory=lambda: [RodState() for _ in range(4)])

    def reset(self):
        g = self.gains
        for r in self.rods:
            r.phi = r.z = r.d = r.e2 = 0.0
            r.mu = _clip(1.0, *g.mu_bounds)
            r.v = _clip(1.0, *g.v_bounds)
            r.saturated = False

    def rod_update(self, rod, x, w, force_dN, fresh, ref, vref, aref, bias=0.0):
        """One rod's cycle; returns the saturated torque (pm, float)."""
        g = self.gains
        st = self.rods[rod]
        e = ref - x
        ed = vref - w
        e2 = ed + g.h1 * e + g.h2 * st.phi
        av = aref + g.h1 * ed + g.h2 * e
        adt, _, s, s1w = friction_terms(g, w)
        reg_mu = st.z * s + s1w
        reg_v = g.sigma2 * w
        band = g.tb_band
        u = g.j * av + g.k_e * e + g.h4 * e2
        u += st.mu * reg_mu + st.v * reg_v + st.d
        u += g.tb * force_dN + g.tb_loss * abs(force_dN) * _clip(vref, -band, band) / band
        u += bias
        limit = g.torque_limit_permille
        st.e2 = e2
        frozen = u > limit or u < -limit
        st.saturated = frozen
        if fresh:
            e2c = _clip(e2, -E2_MAX_INC_S, E2_MAX_INC_S)
            drive = w if frozen else w + g.kz * e2c * s
            z = (st.z + drive * g.dt_s) / (1.0 + adt)
            st.z = _clip(z, -g.z_max, g.z_max)
            if not frozen:
                st.phi = _clip(st.phi + e * g.dt_s, -g.phi_max, g.phi_max)
                st.d = _clip(st.d + g.gamma_d * g.dt_s * e2c, -g.d_max, g.d_max)
                st.mu = _clip(st.mu + g.gamma_mu * g.dt_s * e2c * reg_mu, *g.mu_bounds)
                st.v = _clip(st.v + g.gamma_v * g.dt_s * e2c * reg_v, *g.v_bounds)
        return _clip(u, -limit, limit)


class TwinTrackerConfig:
    """A tracker configuration (the firmware's tracker interface) that runs the float twin
    in the controller, torques rounded to the RPDO's integer per mille: the float
    controller in the loop, to compare closed-loop figures with the fixed-point one."""

    def __init__(self, gains):
        self.gains = gains
        self.torque_limit_permille = gains.torque_limit_permille

    def new(self):
        return TwinTracker(self.gains)


class TwinTracker:
    name = "backstepping-float"

    def __init__(self, gains):
        self.twin = BacksteppingTwin(gains)
        self.saturated = [False] * 4

    def reset(self, meas):
        self.twin.reset()
        self.saturated = [False] * 4

    def update(self, meas, refs, torques, bias_permille=None):
        for rod in range(4):
            u = self.twin.rod_update(
                rod,
                meas.position_inc[rod],
                meas.velocity_inc_s[rod],
                meas.force_dN[rod],
                meas.fresh[rod],
                refs.ref_inc[rod],
                refs.vref_inc_s[rod],
                refs.aref_inc_s2[rod],
                bias_permille[rod] if bias_permille is not None else 0.0,
            )
            torques[rod] = int(round(u))
            self.saturated[rod] = self.twin.rods[rod].saturated
