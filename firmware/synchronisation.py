"""Synchronisation of the four rods: coupling torques added to each rod's tracking law.

A strategy reads the four rods' tracking errors and fills four per mille synchronisation
torques u_syn; `SynchronisedTrackerConfig` adds them to a base tracker's law (the tracker's
`bias_permille`, before its saturation), so that u_i = u_i,ref + u_i,syn as in the paper.

Errors, per rod i (encoder increments, inc/s):
    e_i = x*_i - x_i        tracking error (reference minus measured position)
    de_i = v*_i - v_i       its exact derivative (reference velocity minus the estimate)
The rods follow different references, so synchronisation is defined on tracking errors,
never on positions: every strategy's synchronisation error vanishes under perfect tracking.

Strategies (each class docstring gives its law and its source):
    parallel                 no coupling (u_syn = 0)
    master_slave             rods 2-4 follow rod 1's measured output
    relative_coupling        cross-coupling with the next rod of the ring 1-2-3-4-1
    deviation_coupling       against each of the other three rods
    mean_deviation_coupling  against the mean of the four, a sliding-mode law

Linear strategies: u_i = (kp eps_i + kd deps_i) >> 24 with eps_i the strategy's
synchronisation error, gains Q24 per mille per inc (per inc/s), as firmware/rod_control.py;
products are 64-bit intermediates rounded half up, u_syn saturated to +-limit_permille; the
errors and the sliding variable are stored saturated to int32. The mean of four errors is
kept exact by working in quarter increments (4 e_i - sum e_j). With
zero gains every strategy gives u_syn = 0 exactly, i.e. the parallel controller bit for bit.
Gains are configuration, designed on the host from the plant (hostsim/sync_design.py).
"""

from firmware.int32 import clamp, sat32
from firmware.rod_control import GAIN_HALF, GAIN_Q
from protocol import ids

N = ids.N_RODS
C_Q = 16  # the sliding surface's c, 1/s in Q16
C_HALF = 1 << (C_Q - 1)
QUARTER_Q = GAIN_Q + 2  # gains times quarter increments
QUARTER_HALF = 1 << (QUARTER_Q - 1)
STRATEGIES = (
    "parallel",
    "master_slave",
    "relative_coupling",
    "deviation_coupling",
    "mean_deviation_coupling",
)


def tracking_errors(meas, refs, e_inc, de_inc_s):
    """Fill each rod's tracking error (inc) and its derivative (inc/s), saturated to int32."""
    for rod in range(N):
        e_inc[rod] = sat32(refs.ref_inc[rod] - meas.position_inc[rod])
        de_inc_s[rod] = sat32(refs.vref_inc_s[rod] - meas.velocity_inc_s[rod])


def _check_limit(limit_permille):
    if not 0 <= limit_permille <= 32767:
        raise ValueError("limit_permille must be 0..32767")


class _Coupling:
    """Shared state of a strategy: the errors of the last update (read by tests, telemetry)."""

    def __init__(self, config):
        self.config = config
        self.e_inc = [0] * N
        self.de_inc_s = [0] * N

    def reset(self, meas):
        for rod in range(N):
            self.e_inc[rod] = 0
            self.de_inc_s[rod] = 0


class LinearCouplingConfig:
    """A linear strategy's gains: kp (per mille per inc) and kd (per mille per inc/s), Q24,
    and the bound of each rod's synchronisation torque (per mille)."""

    strategy = None

    def __init__(self, kp_permille_per_inc_q24, kd_permille_per_inc_s_q24, limit_permille):
        _check_limit(limit_permille)
        self.kp_permille_per_inc_q24 = kp_permille_per_inc_q24
        self.kd_permille_per_inc_s_q24 = kd_permille_per_inc_s_q24
        self.limit_permille = limit_permille

    def new(self):
        return self.strategy(self)


def _linear(c, eps_inc, deps_inc_s):
    acc = c.kp_permille_per_inc_q24 * eps_inc + c.kd_permille_per_inc_s_q24 * deps_inc_s
    limit = c.limit_permille
    return clamp((acc + GAIN_HALF) >> GAIN_Q, -limit, limit)


class Parallel:
    """`parallel`: each rod tracks its own reference, no coupling: u_syn,i = 0."""

    name = "parallel"

    def __init__(self, config=None):
        self.config = config

    def reset(self, meas):
        pass

    def update(self, meas, refs, out_permille):
        for rod in range(N):
            out_permille[rod] = 0


class ParallelConfig:
    limit_permille = 0

    def new(self):
        return Parallel(self)


class MasterSlave(_Coupling):
    """`master_slave`: rod 1 is the master; each slave tracks the master's measured output.

    A slave's reference becomes its own reference shifted by the master's tracking error,
    x*_i - e_1, so its error becomes e_i - e_1: with the slave's PD gains this is the base
    law plus u_syn,i = -(kp e_1 + kd de_1), the master's u_syn,1 = 0. Coupling gains below
    the tracker's give a partial master-slave. The slaves see the master's disturbances,
    the master never sees theirs (the drawback the coupling strategies address).
    Source: master-slave synchronous control as compared by Yang, Zuo and Zhang (2011).
    """

    name = "master_slave"

    def update(self, meas, refs, out_permille):
        e, de = self.e_inc, self.de_inc_s
        tracking_errors(meas, refs, e, de)
        c = self.config
        out_permille[0] = 0
        slave = _linear(c, -e[0], -de[0])
        for rod in range(1, N):
            out_permille[rod] = slave


class RelativeCoupling(_Coupling):
    """`relative_coupling`: cross-coupling of each rod with its neighbour in the ring.

    eps_i = e_i - e_(i+1) (rod 4's neighbour is rod 1; the ring 1-2-3-4 runs round the
    belt), u_syn,i = kp eps_i + kd deps_i: a rod behind its neighbour is pushed on, one
    ahead is held back. Source: the relative (cross-) coupling control of Cao, Wang and
    Xiao-Yong (2013), each motor compensated by its error against its neighbour.
    """

    name = "relative_coupling"

    def update(self, meas, refs, out_permille):
        e, de = self.e_inc, self.de_inc_s
        tracking_errors(meas, refs, e, de)
        c = self.config
        for rod in range(N):
            nxt = (rod + 1) % N
            out_permille[rod] = _linear(c, e[rod] - e[nxt], de[rod] - de[nxt])


class DeviationCoupling(_Coupling):
    """`deviation_coupling`: each rod against every other rod.

    eps_i = sum over j != i of (e_i - e_j) = 4 e_i - sum_j e_j, u_syn,i = kp eps_i +
    kd deps_i (one gain for every pair: the four rods carry the same motor and screw).
    Source: deviation coupling control, each motor compensated by the sum of its
    synchronisation errors against all the others (the paper's abstract; the deviation
    coupling structure of Li, Sun and Zhang, 2016, without their mean).
    """

    name = "deviation_coupling"

    def update(self, meas, refs, out_permille):
        e, de = self.e_inc, self.de_inc_s
        tracking_errors(meas, refs, e, de)
        c = self.config
        sum_e = e[0] + e[1] + e[2] + e[3]
        sum_de = de[0] + de[1] + de[2] + de[3]
        for rod in range(N):
            out_permille[rod] = _linear(c, N * e[rod] - sum_e, N * de[rod] - sum_de)


class MeanDeviationCouplingConfig:
    """Mean deviation coupling: the sliding surface's c (1/s, Q16), the law's kp and kd
    (Q24, per mille per inc and per inc/s), the reaching law's rho (per mille) and its
    boundary layer phi (inc/s), the bound of u_syn (per mille). The host folds the
    equivalent control and the reaching law's linear part into kp and kd
    (hostsim/sync_design.py)."""

    def __init__(
        self,
        c_per_s_q16,
        kp_permille_per_inc_q24,
        kd_permille_per_inc_s_q24,
        rho_permille,
        phi_inc_s,
        limit_permille,
    ):
        _check_limit(limit_permille)
        if phi_inc_s <= 0:
            raise ValueError("phi_inc_s must be positive")
        if rho_permille < 0:
            raise ValueError("rho_permille must be >= 0")
        self.c_per_s_q16 = c_per_s_q16
        self.kp_permille_per_inc_q24 = kp_permille_per_inc_q24
        self.kd_permille_per_inc_s_q24 = kd_permille_per_inc_s_q24
        self.rho_permille = rho_permille
        self.phi_inc_s = phi_inc_s
        self.limit_permille = limit_permille

    def new(self):
        return MeanDeviationCoupling(self)


class MeanDeviationCoupling(_Coupling):
    """`mean_deviation_coupling`: each rod against the mean of the four, sliding mode.

        eps_i = e_i - (1/4) sum_j e_j          deps_i = de_i - (1/4) sum_j de_j
        s_i = c eps_i + deps_i
        u_syn,i = (1/b) [(c + a) deps_i + k s_i + rho sat(s_i / phi)]
    with the rod's model x'' = a x' + b u + Delta: the first term is the equivalent
    control, the rest the reaching law, which gives s' = -k s - rho sat(s / phi) up to
    the disturbances' spread. Firmware form: kp = k c / b, kd = (c + a + k) / b on eps,
    deps in quarter increments (exact), plus rho * clamp(s, -phi, phi) // phi.

    Source: the paper's improved mean deviation coupling (its eqs 40-50), after Li, Sun
    and Zhang (2016), corrected: the paper defines the error on positions divided by the
    reference ratio r_i1 = theta*_i / theta*_1, which does not vanish when every rod tracks
    (the mean is in rod 1's units) and whose derivative drops d(1/r_i1)/dt; here it is
    defined on tracking errors, with the exact derivative. The printed reaching law has
    the destabilising sign and sgn(s); here the stabilising sign (the error is reference
    minus measured, so u acts with +1/b) and a boundary layer sat(s / phi) (Slotine and
    Li) so that the law does not chatter.
    """

    name = "mean_deviation_coupling"

    def __init__(self, config):
        _Coupling.__init__(self, config)
        self.s_q2_inc_s = [0] * N  # the last sliding variables, quarter inc/s

    def reset(self, meas):
        _Coupling.reset(self, meas)
        for rod in range(N):
            self.s_q2_inc_s[rod] = 0

    def update(self, meas, refs, out_permille):
        e, de = self.e_inc, self.de_inc_s
        tracking_errors(meas, refs, e, de)
        c = self.config
        sum_e = e[0] + e[1] + e[2] + e[3]
        sum_de = de[0] + de[1] + de[2] + de[3]
        phi_q2 = N * c.phi_inc_s
        limit = c.limit_permille
        for rod in range(N):
            eps_q2 = N * e[rod] - sum_e  # quarter increments: 4 (e_i - mean)
            deps_q2 = N * de[rod] - sum_de
            s_q2 = sat32(((c.c_per_s_q16 * eps_q2 + C_HALF) >> C_Q) + deps_q2)
            self.s_q2_inc_s[rod] = s_q2
            acc = c.kp_permille_per_inc_q24 * eps_q2 + c.kd_permille_per_inc_s_q24 * deps_q2
            u = (acc + QUARTER_HALF) >> QUARTER_Q
            u += c.rho_permille * clamp(s_q2, -phi_q2, phi_q2) // phi_q2
            out_permille[rod] = clamp(u, -limit, limit)


class MasterSlaveConfig(LinearCouplingConfig):
    strategy = MasterSlave


class RelativeCouplingConfig(LinearCouplingConfig):
    strategy = RelativeCoupling


class DeviationCouplingConfig(LinearCouplingConfig):
    strategy = DeviationCoupling


class SynchronisedTracker:
    """A base tracker plus a strategy's synchronisation torques, with the tracker interface
    (firmware/rod_control.py ParallelPd): u_syn goes in as the base law's bias, before its
    saturation, so the saturation flags and any anti-windup see the final command."""

    def __init__(self, base, sync):
        self.base = base
        self.sync = sync
        self.name = base.name + "+" + sync.name
        self.u_syn_permille = [0] * N

    @property
    def saturated(self):
        return self.base.saturated

    def reset(self, meas):
        self.base.reset(meas)
        self.sync.reset(meas)
        for rod in range(N):
            self.u_syn_permille[rod] = 0

    def update(self, meas, refs, torques, bias_permille=None):
        u_syn = self.u_syn_permille
        self.sync.update(meas, refs, u_syn)
        if bias_permille is not None:
            for rod in range(N):
                u_syn[rod] += bias_permille[rod]
        self.base.update(meas, refs, torques, u_syn)


class SynchronisedTrackerConfig:
    """Configuration of a base tracker (`new()`, `torque_limit_permille`) with a strategy."""

    def __init__(self, tracker, sync):
        self.tracker = tracker
        self.sync = sync
        self.torque_limit_permille = tracker.torque_limit_permille

    def new(self):
        return SynchronisedTracker(self.tracker.new(), self.sync.new())
