"""Host-side design of the synchronisation gains (firmware/synchronisation.py) from the plant.

Every strategy is tuned on the same plant with the same effort budget, so that a comparison
ranks the strategies and not their tuning:

- The loop the coupling acts on is the PD's: the same mass M (hostsim/tuning.py: the rotor
  alone on the coupled plant, rotor plus load on the independent one) and bandwidth w.
  The PD's stiffness and damping are kp = M w^2 and kd = 2 zeta M w (less the plant's own
  damping, as tuning.py places it).
- Budget: a strategy's coupling is u_syn = K C e (C its coupling matrix, e the four
  tracking errors); with every |e_j| <= E its largest torque is |K| ||C||_inf E. Each
  strategy gets K ||C||_inf = budget x (kp, kd): the same peak coupling torque for the same
  worst-case error and error rate. ||C||_inf is 1 for master-slave (a slave's row is -1 at
  the master), 2 for relative coupling (+1, -1), 6 for deviation coupling (3, -1, -1, -1)
  and 1.5 for mean deviation coupling (3/4, -1/4, -1/4, -1/4). With budget 1, master-slave
  is the textbook one (the slaves' PD acts on the master's error with its own gains).
- Mean deviation coupling is a sliding-mode law, u = (1/b)((c + a) deps + k s +
  rho sat(s / phi)) with s = c eps + deps, b = 1/M and a = -(loop damping)/M: its linear
  part is kp = k c M, kd = (c + a + k) M. It takes the budget's stiffness with a double pole
  c = k (real c and k need (c + k)^2 >= 4 c k, so the damping cannot also meet the budget:
  it is the least damping the structure allows, about 1.5 x the budget's). rho covers the
  friction's spread between rods (the LuGre drift moves mu by +-20 %: 0.4 of the static
  friction) and phi is c times BOUNDARY_ERROR_M, the boundary layer in error units.

Units: SI on the host, the firmware's Q24 per mille per inc (per inc/s) and Q16 1/s out.
"""

import math
from dataclasses import dataclass

from firmware import synchronisation as fsync
from firmware.rod_control import GAIN_Q
from hostsim.plant.friction import LuGreParams
from hostsim.plant.params import RodParams
from hostsim.tuning import M_PER_INC, PdDesign, design_for_plant, newton_per_permille

STRATEGIES = fsync.STRATEGIES
COUPLING_NORM = {
    "master_slave": 1.0,
    "relative_coupling": 2.0,
    "deviation_coupling": 6.0,
    "mean_deviation_coupling": 1.5,
}
FRICTION_SPREAD = 0.4  # mu drifts in 0.8..1.2 (hostsim/plant/friction.py default drift)
BOUNDARY_ERROR_M = 200e-6  # the boundary layer: sat(s/phi) is linear within 0.2 mm (measured:
# 0.05 mm chatters, a 30 Hz ripple in the rod forces; 0.5 mm gives away synchronisation)


@dataclass(frozen=True)
class SyncDesign:
    budget: float = 1.0  # K ||C||_inf as a fraction of the PD's kp and kd
    friction_spread: float = FRICTION_SPREAD
    boundary_error_m: float = BOUNDARY_ERROR_M


def check_strategy(name: str) -> str:
    if name not in STRATEGIES:
        choices = ", ".join(STRATEGIES)
        raise ValueError("unknown synchronisation %r: use one of %s" % (name, choices))
    return name


def loop_of_pd(params: RodParams, pd: PdDesign) -> tuple[float, float, float]:
    """(M kg, w rad/s, loop damping N s/m) of the PD's design (hostsim/tuning.py)."""
    w = 2 * math.pi * pd.bandwidth_Hz
    if pd.feedback_on_rotor_only:
        p = params.screw.m_per_rad
        return params.motor.rotor_inertia_kg_m2 / (p * p), w, 0.0
    return params.rod_side_mass_kg, w, params.rod_side_damping_N_s_per_m


def design_sync(
    name: str,
    params: RodParams | None = None,
    pd: PdDesign | None = None,
    limit_permille: int = 3000,
    design: SyncDesign | None = None,
    zero_gains: bool = False,
):
    """The firmware configuration of strategy `name` for this plant. zero_gains: the same
    strategy with every coupling gain 0 (it must then act as `parallel`)."""
    check_strategy(name)
    params = params or RodParams()
    pd = pd or PdDesign()
    design = design or SyncDesign()
    if name == "parallel":
        return fsync.ParallelConfig()
    mass, w, damping = loop_of_pd(params, pd)
    n_per_permille = newton_per_permille(params)
    scale = (1 << GAIN_Q) * M_PER_INC / n_per_permille

    def q24(gain_si: float) -> int:
        return 0 if zero_gains else round(gain_si * scale)

    kp_pd = mass * w * w
    kd_pd = max(0.0, 2 * pd.damping_ratio * mass * w - damping)
    norm = COUPLING_NORM[name]
    if name != "mean_deviation_coupling":
        config = {
            "master_slave": fsync.MasterSlaveConfig,
            "relative_coupling": fsync.RelativeCouplingConfig,
            "deviation_coupling": fsync.DeviationCouplingConfig,
        }[name]
        k = design.budget / norm
        return config(q24(k * kp_pd), q24(k * kd_pd), limit_permille)
    c = math.sqrt(design.budget * kp_pd / (norm * mass))  # k c M = budget kp / norm, k = c
    a = -damping / mass
    kp = c * c * mass
    kd = (c + a + c) * mass
    static_N = LuGreParams().static_Nm * params.screw.efficiency / params.screw.m_per_rad
    rho = 0 if zero_gains else round(design.friction_spread * static_N / n_per_permille)
    phi_inc_s = max(1, round(c * design.boundary_error_m / M_PER_INC))
    return fsync.MeanDeviationCouplingConfig(
        0 if zero_gains else round(c * (1 << fsync.C_Q)),
        q24(kp),
        q24(kd),
        rho,
        phi_inc_s,
        limit_permille,
    )


def synchronised(tracker, config):
    """The tracker configuration with the run's strategy `config.sync` (a RunConfig), its
    gains designed on the PD's loop of the run's plant; the tracker itself for parallel."""
    if check_strategy(config.sync) == "parallel":
        return tracker
    pd = config.pd_design or design_for_plant(config.plant)
    sync = design_sync(config.sync, config.rod_params, pd, tracker.torque_limit_permille)
    return fsync.SynchronisedTrackerConfig(tracker, sync)
