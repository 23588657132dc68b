"""Float twin (oracle) of firmware/synchronisation.py: the same laws in real arithmetic.

Host-only. `sync_torques_permille(config, e_inc, de_inc_s)` reads the firmware's own integer
configuration (so both sides describe the same law) and returns the four synchronisation
torques in per mille as floats: exact means, exact gains (Q24 and Q16 as real numbers),
sat(s / phi) without rounding, the same bound. The fixed-point law differs from it only by
its roundings: at most 0.5 per mille for the linear strategies (one rounding of the sum),
and for mean deviation coupling 0.5 + 1 (the floor of the boundary-layer term) plus
rho / (4 phi) per quarter inc/s of rounding in s.

Units: errors inc and inc/s, as the firmware's.
"""

from firmware import synchronisation as fsync

Q24 = float(1 << 24)
Q16 = float(1 << 16)


def _bound(u: float, limit: int) -> float:
    return max(-float(limit), min(float(limit), u))


def sync_torques_permille(config, e_inc, de_inc_s) -> list[float]:
    e = [float(v) for v in e_inc]
    de = [float(v) for v in de_inc_s]
    n = len(e)
    if isinstance(config, fsync.ParallelConfig):
        return [0.0] * n
    if isinstance(config, fsync.MeanDeviationCouplingConfig):
        mean_e, mean_de = sum(e) / n, sum(de) / n
        out = []
        c = config.c_per_s_q16 / Q16
        for i in range(n):
            eps, deps = e[i] - mean_e, de[i] - mean_de
            s = c * eps + deps
            kp = config.kp_permille_per_inc_q24 / Q24
            kd = config.kd_permille_per_inc_s_q24 / Q24
            u = kp * eps + kd * deps
            sat = max(-1.0, min(1.0, s / config.phi_inc_s))
            out.append(_bound(u + config.rho_permille * sat, config.limit_permille))
        return out
    kp = config.kp_permille_per_inc_q24 / Q24
    kd = config.kd_permille_per_inc_s_q24 / Q24
    if isinstance(config, fsync.MasterSlaveConfig):
        eps = [0.0] + [-e[0]] * (n - 1)
        deps = [0.0] + [-de[0]] * (n - 1)
    elif isinstance(config, fsync.RelativeCouplingConfig):
        eps = [e[i] - e[(i + 1) % n] for i in range(n)]
        deps = [de[i] - de[(i + 1) % n] for i in range(n)]
    elif isinstance(config, fsync.DeviationCouplingConfig):
        eps = [sum(e[i] - e[j] for j in range(n) if j != i) for i in range(n)]
        deps = [sum(de[i] - de[j] for j in range(n) if j != i) for i in range(n)]
    else:
        raise TypeError("not a synchronisation configuration: %r" % (config,))
    return [_bound(kp * eps[i] + kd * deps[i], config.limit_permille) for i in range(n)]


def tolerance_permille(config) -> float:
    """The largest |fixed - twin| the firmware's roundings allow for this configuration."""
    if isinstance(config, fsync.MeanDeviationCouplingConfig):
        # s is rounded by at most 1/2 quarter inc/s; sat's slope is rho / (4 phi) per one
        return 1.5 + config.rho_permille / (2.0 * fsync.N * config.phi_inc_s)
    return 0.5
