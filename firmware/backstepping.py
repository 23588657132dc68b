"""Tracker `backstepping`: robust adaptive integral backstepping with a LuGre observer, per rod.

The seed paper's position tracker (its eqs 51-69), corrected, in torque mode and integers.
Each rod is a motor shaft driving the screw; in the rod's units (x in encoder increments,
w = x' in inc/s, torques in per mille of rated torque, pm) the shaft obeys

    J w' = u - F_f(z, w) - T_b - D
    F_f  = mu z S(w) + (mu sigma1 + v sigma2) w,   S(w) = sigma0 - sigma1 a(w)
    z'   = w - a(w) z,   a(w) = sigma0 |w| / g(w),   g(w) = Fc + (Fs - Fc) exp(-(w / ws)^2)

J and T_b's gain are configuration. On the coupled plant J is the rotor's inertia alone:
the load cell measures the strap force behind the nut, so the trunk's dynamics enter only
through T_b (on the independent plant the host sets T_b's gain to 0 and J to the rotor plus
the reflected load: hostsim/tuning_backstepping.py design_for_plant). The drive closes the
current loop, so the command u is a torque and the back-EMF term of the
paper's eq 64 (Km Ke / Ra) w cancels: the bracket of eq 64 is what we send.

The law (e = x* - x, phi = integral of e, e2 the second backstepping error):

    e2 = e' + h1 e + h2 phi                                            (eq 55)
    u  = J (x*'' + h1 e' + h2 e) + k_e e + h4 e2                       (eq 64, corrected)
       + mu^ z^ S(w) + (mu^ sigma1 + v^ sigma2) w + D^ + T_b + bias
    z^' = w - a(w) z^ + gamma_z h3 e2 S(w),  h3 = 1 / k_e              (eq 60, corrected)
    D^' = gamma_D e2,  mu^' = gamma_mu e2 (z^ S(w) + sigma1 w),
    v^' = gamma_v e2 sigma2 w                                           (eq 67)

With V = e^2/2 + h2 phi^2/2 + h3 J e2^2/2 + mu z~^2/(2 gamma_z) + the adaptation errors'
quadratic forms (gamma_D = eta1 h3 and so on in the paper's names), V' = -h1 e^2 -
h3 h4 e2^2 - mu a(w) z~^2 / gamma_z <= 0. The ideal closed loop (estimates right) is
J phi''' + (J h1 + h4) phi'' + (J h2 + k_e + h1 h4) phi' + h2 h4 phi = 0; the host
(hostsim/tuning_backstepping.py) places it.

What we changed from the printed equations, and why:
- Eq 64 feeds forward mu^ v^ (sigma0 - ...) and (mu sigma1 + v sigma2) w with the true,
  unknown mu and v. The friction it must cancel is mu z S + (mu sigma1 + v sigma2) w, so the
  estimate of it is mu^ z^ S + (mu^ sigma1 + v^ sigma2) w: z^ where v^ is printed, and the
  estimates where the true values are. Its e / h3 term is our k_e e, with h3 = 1 / k_e.
- Eq 60 has the unmeasurable z on its right-hand side; an observer can only use z^. With
  z^ there the observer error obeys z~' = -a z~ - gamma_z h3 e2 S, whose injection term is
  what cancels the mu z~ S term of V' (the identity under eq 65 is mu z - mu^ z^ =
  mu z~ + mu~ z^, not mu z~ + mu~ z). gamma_z weighs the observer in V: the paper's
  gamma_z = 1 is not dimensionless (z and e2 have different units), and in our units it
  would move z^ across its whole range in one cycle, so the host sets it from a time
  constant (hostsim/tuning_backstepping.py).
- Eq 65 writes e_ref where e_ref2 belongs (in -h3 h4 e^2 and h3 e D~); eq 66 is right.
- Eq 69 claims more than V' <= 0 gives: V' is only semi-definite (no adaptation errors in
  it, and the z~ term vanishes at w = 0), so e -> 0 follows, convergence of the estimates
  does not. The paper states bounds 0 < mu_min < mu < mu_max but no projection; with
  integers and bounded actuators we add it: every estimate (z^, mu^, v^, D^) is clipped to
  configured bounds after each update (clipping a scalar towards an interval that holds the
  true value never increases its error, so V still does not grow), and phi is clamped.
- Anti-windup: when the command saturates, phi and the adaptive laws (and the observer's
  injection) freeze; the bristle model part of the observer keeps running.
- T_b: the paper leaves it as the load torque. Here T_b = p F / eta when the motor drives
  the load and eta_b p F when it is back-driven (p = lead / 2 pi, F the load cell's rod
  force), which is the screw the plant models: p F + (1/eta - 1) p |F| sgn(w), with
  eta_b = 2 - 1/eta. sgn(w) is taken on the reference velocity through a boundary layer
  sat(v* / band), so the loss term does not chatter at reversals.

Velocity: w is the measure phase's estimate (firmware/cycle.py: the backward difference of
the last two fresh encoder samples), the same signal the PD uses; no extra filter. A stale
rod (no fresh TPDO1) gets a torque from its held measurement but updates neither phi nor
any estimate (nothing is learnt from old data).

Discretisation, once per cycle of dt_us: the torque uses the estimates of the previous
cycle; phi, D^, mu^, v^ are explicit Euler steps; the observer's linear part is a backward
Euler step, z+ = (z + dt (w + L)) / (1 + a dt), unconditionally stable and, without the
injection L, a convex combination of z and its steady state sgn(w) g / sigma0 (a dt
reaches thousands in sliding). The bristle rate in the friction terms is that step's mean,
(w - a z) / (1 + a dt), so sigma1 enters S and the sigma1 w term as sigma1' = sigma1 /
(1 + a dt): the plant's own choice (hostsim/plant/friction.py). With the instantaneous
rate w - a z, sigma1 a would reach 10^4 pm/inc in sliding and turn a quarter-increment
error of z^ or one velocity quantum into a full-scale torque kick (the first closed-loop
trial diverged that way); for a dt -> 0 both are the paper's continuous law.

Representation (all stored values int32, products 64-bit intermediates, every rescaling
rounded half up by rshift_round, the divisions rounded by div_round or floored by //):
- torques are summed in pm Q32 and rounded once, then saturated to +-torque_limit_permille;
- phi in inc us (phi_inc_us), z^ in inc Q16, mu^ and v^ Q24 (1.0 = 2^24), D^ in pm Q16;
- gains carry their units and Q in their names; per-cycle gains include dt.
g(w) uses fxmath.exp_neg_q30; (w / ws)^2 is clamped at 25 (exp(-25) is below 2^-30).

Scaling and overflow (default design, 2 ms cycle; int32 inputs, |w| clamped at 2^22 inc/s,
e2 at 2^24 inc/s in the laws): stored values are clamped (phi, estimates) or saturated
(e2, torque) to their ranges; friction_terms returns a dt < 2^28 (Q16), S in
[sigma0 - sigma1 / dt, sigma0] (Q12, < 2^18) and sigma1' w, whose size is at most
sigma1 g / (sigma0 dt) ~ 100 pm (Q16, < 2^23). The largest intermediates are
k_e e and h2 phi (< 2^58) and the v law's product (< 2^63): 64-bit, never stored. On
MicroPython's 64-bit unix port values above 2^62 become long ints: slower, not different.
"""

from firmware.fxmath import exp_neg_q30
from firmware.int32 import clamp, div_round, rshift_round, sat32
from protocol import ids

N = ids.N_RODS
ONE_Q16 = 1 << 16
ONE_Q24 = 1 << 24
US_PER_S = 1000000
W_MAX_INC_S = 1 << 22  # 1600 rad/s at the motor, above its no-load speed
E2_MAX_INC_S = 1 << 24  # e2 as seen by the observer and the adaptive laws
WS_SPAN = 5  # exp(-(w / ws)^2) is taken as 0 beyond 5 ws
# rounding half up of a >> n, inlined in the hot path (int32.rshift_round's expression):
# R<n> = 2^(n - 1)
R8 = 1 << 7
R12 = 1 << 11
R16 = 1 << 15
R20 = 1 << 19
R30 = 1 << 29
R32 = 1 << 31
R40 = 1 << 39


class BacksteppingConfig:
    """Integer configuration of the tracker (designed on the host:
    hostsim/tuning_backstepping.py). Arguments in the order of `FIELDS`; `args()` gives
    them back (the MicroPython replay rebuilds a configuration from that list)."""

    FIELDS = (
        "dt_us",
        "j_permille_per_inc_s2_q32",  # rotor inertia J
        "h1_per_s_q16",
        "h2_per_s2_q16",
        "ke_permille_per_inc_q32",  # k_e = 1 / h3
        "h4_permille_per_inc_s_q32",
        "fc_permille_q16",  # LuGre Coulomb level Fc
        "fs_permille_q16",  # static level Fs
        "ws_inc_s",  # Stribeck speed
        "sigma0_permille_per_inc_q12",
        "sigma1_permille_s_per_inc_q32",
        "sigma2_permille_s_per_inc_q32",
        "kz_inc_per_permille_q32",  # gamma_z h3, the observer's injection gain
        "gd_dt_permille_per_inc_s_q32",  # gamma_D dt
        "gmu_dt_per_permille_inc_s_q56",  # gamma_mu dt
        "gv_dt_per_permille_inc_s_q56",  # gamma_v dt
        "tb_permille_per_dN_q32",  # p / (rated torque): load torque per load-cell unit
        "tb_loss_permille_per_dN_q32",  # (1/eta - 1) p / (rated torque)
        "tb_band_inc_s",  # boundary layer of the screw loss's sgn(v*)
        "z_max_inc_q16",
        "mu_min_q24",
        "mu_max_q24",
        "v_min_q24",
        "v_max_q24",
        "d_max_permille_q16",
        "phi_max_inc_us",
        "torque_limit_permille",
    )

    def __init__(self, *values):
        if len(values) != len(self.FIELDS):
            raise ValueError("BacksteppingConfig takes %d values" % len(self.FIELDS))
        for name, value in zip(self.FIELDS, values):
            setattr(self, name, value)
        if self.dt_us <= 0 or self.ws_inc_s <= 0 or self.tb_band_inc_s <= 0:
            raise ValueError("dt_us, ws_inc_s and tb_band_inc_s must be positive")
        if not 0 < self.fc_permille_q16 <= self.fs_permille_q16:
            raise ValueError("need 0 < Fc <= Fs")
        if not 0 < self.mu_min_q24 <= self.mu_max_q24 or not 0 < self.v_min_q24 <= self.v_max_q24:
            raise ValueError("need 0 < min <= max for mu and v")
        if not 0 <= self.torque_limit_permille <= 32767:
            raise ValueError("torque_limit_permille must be 0..32767")
        # per-cycle constants
        self.dt_s_q32 = (self.dt_us << 32) // US_PER_S
        # h2 per microsecond of phi_inc_us: h2 phi in inc/s
        self.h2_per_s_us_q40 = (self.h2_per_s2_q16 << 24) // US_PER_S
        # sigma0 dt (for a dt = sigma0 |w| dt / g) and sigma1 / dt (sigma1 a = that x a dt)
        self.k_adt_q32 = rshift_round(self.sigma0_permille_per_inc_q12 * self.dt_s_q32, 12)
        self.s1_per_dt_q16 = div_round(
            self.sigma1_permille_s_per_inc_q32 * US_PER_S, self.dt_us << 16
        )
        self.ws2 = self.ws_inc_s * self.ws_inc_s
        self.ws_span_inc_s = WS_SPAN * self.ws_inc_s
        self.dfs_permille_q16 = self.fs_permille_q16 - self.fc_permille_q16

    def args(self):
        return [getattr(self, name) for name in self.FIELDS]

    def new(self):
        """The stateful tracker this configuration describes."""
        return Backstepping(self)


def friction_terms(c, w_inc_s, out):
    """The LuGre model's terms at speed w for configuration c, into out[0:3]: a dt Q16,
    S pm/inc Q12 and sigma1' w pm Q16, with S = sigma0 - sigma1' a and sigma1' =
    sigma1 / (1 + a dt) (module docstring: the bristle rate is the backward Euler step's
    mean). A caller's list rather than a returned tuple: the control step allocates
    nothing here (MicroPython would allocate a tuple per rod and cycle)."""
    wa = w_inc_s if w_inc_s >= 0 else -w_inc_s
    if wa > W_MAX_INC_S:
        wa = W_MAX_INC_S
    xs = wa if wa < c.ws_span_inc_s else c.ws_span_inc_s
    ex_q30 = exp_neg_q30(-(((xs * xs) << 24) // c.ws2))
    g_q16 = c.fc_permille_q16 + ((c.dfs_permille_q16 * ex_q30 + R30) >> 30)
    adt_q16 = (c.k_adt_q32 * wa) // g_q16
    frac_q16 = div_round(adt_q16 << 16, ONE_Q16 + adt_q16)
    s_q12 = c.sigma0_permille_per_inc_q12 - ((c.s1_per_dt_q16 * frac_q16 + R20) >> 20)
    s1w_q16 = (c.sigma1_permille_s_per_inc_q32 * w_inc_s + R16) >> 16
    out[0] = adt_q16
    out[1] = s_q12
    out[2] = (s1w_q16 * (ONE_Q16 - frac_q16) + R16) >> 16


class Backstepping:
    """Tracker `backstepping` (the tracker interface of firmware/rod_control.py ParallelPd,
    with the optional per mille `bias_permille` added to each rod's law before saturation).
    State per rod: phi_inc_us, z_inc_q16, mu_q24, v_q24, d_permille_q16."""

    name = "backstepping"

    def __init__(self, config):
        self.config = config
        self.saturated = [False] * N
        self.phi_inc_us = [0] * N
        self.z_inc_q16 = [0] * N
        self.mu_q24 = [ONE_Q24] * N
        self.v_q24 = [ONE_Q24] * N
        self.d_permille_q16 = [0] * N
        self.e2_inc_s = [0] * N  # last cycle's second error (telemetry, tests)
        self._friction = [0, 0, 0]  # friction_terms' output, reused every rod and cycle

    def reset(self, meas):
        """A run starts: no integral, bristles relaxed, nominal friction, no disturbance."""
        c = self.config
        for rod in range(N):
            self.saturated[rod] = False
            self.phi_inc_us[rod] = 0
            self.z_inc_q16[rod] = 0
            self.mu_q24[rod] = clamp(ONE_Q24, c.mu_min_q24, c.mu_max_q24)
            self.v_q24[rod] = clamp(ONE_Q24, c.v_min_q24, c.v_max_q24)
            self.d_permille_q16[rod] = 0
            self.e2_inc_s[rod] = 0

    def update(self, meas, refs, torques, bias_permille=None):
        limit = self.config.torque_limit_permille
        for rod in range(N):
            bias = bias_permille[rod] if bias_permille is not None else 0
            torque = self._rod(rod, meas, refs, bias)
            self.saturated[rod] = torque > limit or torque < -limit
            torques[rod] = clamp(torque, -limit, limit)

    def _rod(self, rod, meas, refs, bias):
        """One rod's command (pm, unsaturated); then its integrator, observer and
        estimates step, unless the command saturates or the sample is stale."""
        c = self.config
        w = meas.velocity_inc_s[rod]
        e = sat32(refs.ref_inc[rod] - meas.position_inc[rod])
        ed = sat32(refs.vref_inc_s[rod] - w)
        vref = refs.vref_inc_s[rod]
        phi = self.phi_inc_us[rod]
        e2 = sat32(
            ed + ((c.h1_per_s_q16 * e + R16) >> 16) + ((c.h2_per_s_us_q40 * phi + R40) >> 40)
        )
        av = sat32(
            refs.aref_inc_s2[rod]
            + ((c.h1_per_s_q16 * ed + R16) >> 16)
            + ((c.h2_per_s2_q16 * e + R16) >> 16)
        )
        fr = self._friction
        friction_terms(c, w, fr)
        adt_q16 = fr[0]
        s_q12 = fr[1]
        s1w_q16 = fr[2]
        z = self.z_inc_q16[rod]
        mu = self.mu_q24[rod]
        v = self.v_q24[rod]
        zs_q28 = z * s_q12
        s2w_q16 = (c.sigma2_permille_s_per_inc_q32 * w + R16) >> 16
        reg_mu_q16 = ((zs_q28 + R12) >> 12) + s1w_q16  # dF_f / dmu, pm
        force = meas.force_dN[rod]
        force_abs = force if force >= 0 else -force
        band = c.tb_band_inc_s
        acc = c.j_permille_per_inc_s2_q32 * av
        acc += c.ke_permille_per_inc_q32 * e
        acc += c.h4_permille_per_inc_s_q32 * e2
        acc += (mu * reg_mu_q16 + v * s2w_q16 + R8) >> 8
        acc += self.d_permille_q16[rod] << 16
        acc += c.tb_permille_per_dN_q32 * force
        acc += (c.tb_loss_permille_per_dN_q32 * force_abs * clamp(vref, -band, band)) // band
        acc += bias << 32
        torque = sat32((acc + R32) >> 32)
        self.e2_inc_s[rod] = e2
        if not meas.fresh[rod]:
            return torque
        limit = c.torque_limit_permille
        frozen = torque > limit or torque < -limit
        # observer: bristle model always, the injection only while the loop is not saturated
        e2c = clamp(e2, -E2_MAX_INC_S, E2_MAX_INC_S)
        drive = w
        if not frozen:
            inj = (c.kz_inc_per_permille_q32 * ((e2c * s_q12 + R12) >> 12) + R32) >> 32
            drive = sat32(w + inj)
        dz_q16 = (drive * c.dt_s_q32 + R16) >> 16
        z = div_round((z + dz_q16) << 16, ONE_Q16 + adt_q16)
        self.z_inc_q16[rod] = clamp(z, -c.z_max_inc_q16, c.z_max_inc_q16)
        if frozen:
            return torque
        self.phi_inc_us[rod] = clamp(phi + e * c.dt_us, -c.phi_max_inc_us, c.phi_max_inc_us)
        d = self.d_permille_q16[rod] + ((c.gd_dt_permille_per_inc_s_q32 * e2c + R16) >> 16)
        self.d_permille_q16[rod] = clamp(d, -c.d_max_permille_q16, c.d_max_permille_q16)
        t_mu = (e2c * reg_mu_q16 + R16) >> 16
        mu += (c.gmu_dt_per_permille_inc_s_q56 * t_mu + R32) >> 32
        self.mu_q24[rod] = clamp(mu, c.mu_min_q24, c.mu_max_q24)
        t_v = (e2c * s2w_q16 + R16) >> 16
        v += (c.gv_dt_per_permille_inc_s_q56 * t_v + R32) >> 32
        self.v_q24[rod] = clamp(v, c.v_min_q24, c.v_max_q24)
        return torque
