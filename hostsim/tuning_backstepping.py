"""Host-side design of the backstepping tracker's gains from the plant's physical parameters.

Units of the result (`BacksteppingGains`, floats): the rod's, as the firmware works in them:
positions in encoder increments (inc), speeds inc/s, torques in per mille of rated torque
(pm), time in s. `to_config` rounds them into firmware/backstepping.py's integer formats.

Which inertia: on the coupled plant the rotor's alone. The load cell measures the strap
force behind the nut, and the law feeds it forward as T_b; what is left between torque and
encoder is the rotor, its shaft friction and the screw's loss. (The independent plant is
the exception: `design_for_plant`.) This is also the coupled plant's
reason for placing the PD on the rotor (hostsim/tuning.py): through the 20 kN/m straps the
encoder sees the rotor alone at high frequency. Unlike the PD, the backstepping law does not
have to push against the strap's spring: T_b takes the strap force out of the loop.

Gains: the ideal closed loop (estimates right) is
J phi''' + (J h1 + h4) phi'' + (J h2 + k_e + h1 h4) phi' + h2 h4 phi = 0. A triple pole at
lambda gives h1 = lambda, h4 = 2 lambda J, h2 = lambda^2 / 2, k_e = lambda^2 J / 2 (one free
choice among four gains for three coefficients: h1 = lambda). Adaptation: in steady state the
second error is e2 = dT / h4 for a torque mismatch dT, so a parameter whose regressor has
size r converges at the rate gamma r^2 / h4; each gamma comes from a time constant tau:
gamma_D = h4 / tau_D, gamma_mu = h4 / (tau_mu Fc^2) (the mu regressor is the Stribeck level
in sliding), gamma_v = h4 / (tau_v (sigma2 w_v)^2) at a typical speed w_v. The observer's injection
gamma_z h3 e2 S corrects z~ at the rate gamma_z h3 mu S^2 / h4 by the same argument, so
kz = gamma_z h3 = h4 / (tau_z sigma0^2) (S <= sigma0); the paper's gamma_z = 1 would be
kz = 1 / k_e, 4e6 times larger here, and threw z^ across its range in one cycle.

Friction: the plant's LuGre nominal set (hostsim/plant/friction.py), which the drifting
mu, v multiply; the bounds on mu and v contain the plant's drift intervals (0.8-1.2,
0.7-1.3) with margin; z^ is bounded by the true state's bound Fs / sigma0.
"""

import math
from dataclasses import dataclass

from firmware.backstepping import BacksteppingConfig
from hostsim.plant.friction import LuGreParams
from hostsim.plant.params import RATED_TORQUE_NM, RodParams
from protocol import units

RAD_PER_INC = 2 * math.pi / units.INC_PER_REV
NM_PER_PERMILLE = RATED_TORQUE_NM * 1e-3
M_PER_INC = units.UM_PER_INC_NUM / units.UM_PER_INC_DEN * 1e-6


@dataclass(frozen=True)
class BacksteppingDesign:
    pole_rad_s: float = 60.0  # lambda: the triple pole of the ideal closed loop
    tau_z_s: float = 0.1  # the observer injection's time constant (sets gamma_z)
    tau_d_s: float = 0.5
    tau_mu_s: float = 1.0
    tau_v_s: float = 2.0
    v_speed_rad_s: float = 50.0  # w_v, typical motor speed for the viscous regressor
    mu_bounds: tuple[float, float] = (0.6, 1.4)
    v_bounds: tuple[float, float] = (0.5, 1.5)
    d_max_permille: float = 300.0
    phi_torque_permille: float = 300.0  # phi is clamped where h2 h4 phi reaches this
    torque_limit_permille: int = 3000
    loss_band_m_s: float = 2e-3  # boundary layer of the screw loss's sgn(v*)
    # feed the load cell forward as T_b and place the loop on the rotor; False: no T_b, the
    # loop on the rotor plus the rod's equivalent load mass (the independent plant)
    load_cell_feedforward: bool = True


def design_for_plant(plant: str) -> BacksteppingDesign:
    """The coupled plant's straps make the load cell's force a smooth signal: fed forward,
    it leaves the rotor alone in the loop. The independent plant's load is a rigid mass
    whose inertial force the load cell reads too: fed forward a cycle late, it is a
    delayed feedback of the rotor's own acceleration with gain m p^2 / J_rotor = 17, which
    is unstable (measured: the rods oscillate within 0.2 s). There the loop is placed on
    the reflected inertia and the load is left to the integral and D^."""
    if plant == "independent":
        return BacksteppingDesign(load_cell_feedforward=False)
    return BacksteppingDesign()


@dataclass(frozen=True)
class BacksteppingGains:
    """The law's constants in rod units (module docstring); the float twin's input."""

    dt_s: float
    j: float  # pm / (inc/s^2)
    h1: float  # 1/s
    h2: float  # 1/s^2
    k_e: float  # pm / inc
    h4: float  # pm / (inc/s)
    fc: float  # pm
    fs: float  # pm
    ws: float  # inc/s
    sigma0: float  # pm / inc
    sigma1: float  # pm s / inc
    sigma2: float  # pm s / inc
    kz: float  # gamma_z h3, inc / pm
    gamma_d: float  # pm / inc
    gamma_mu: float  # 1 / (pm^2 s) per inc/s
    gamma_v: float
    tb: float  # pm / dN
    tb_loss: float  # pm / dN
    tb_band: float  # inc/s
    z_max: float  # inc
    mu_bounds: tuple[float, float]
    v_bounds: tuple[float, float]
    d_max: float  # pm
    phi_max: float  # inc s
    torque_limit_permille: int


def design_gains(
    params: RodParams | None = None,
    design: BacksteppingDesign | None = None,
    cycle_us: int = units.DEFAULT_CYCLE_US,
    lugre: LuGreParams | None = None,
) -> BacksteppingGains:
    params = params or RodParams()
    design = design or BacksteppingDesign()
    lugre = lugre or LuGreParams()
    r = RAD_PER_INC
    t = NM_PER_PERMILLE
    if design.load_cell_feedforward:
        j = params.motor.rotor_inertia_kg_m2 * r / t
    else:
        j = params.reflected_inertia_kg_m2 * r / t
    lam = design.pole_rad_s
    h1 = lam
    h2 = lam * lam / 2
    k_e = lam * lam * j / 2
    h4 = 2 * lam * j
    fc = lugre.coulomb_Nm / t
    sigma2 = lugre.sigma2_Nm_s_per_rad * r / t
    w_v = design.v_speed_rad_s / r
    eta = params.screw.efficiency
    tb = 0.1 * params.screw.m_per_rad / t if design.load_cell_feedforward else 0.0
    return BacksteppingGains(
        dt_s=cycle_us * 1e-6,
        j=j,
        h1=h1,
        h2=h2,
        k_e=k_e,
        h4=h4,
        fc=fc,
        fs=lugre.static_Nm / t,
        ws=lugre.stribeck_rad_s / r,
        sigma0=lugre.sigma0_Nm_per_rad * r / t,
        sigma1=lugre.sigma1_Nm_s_per_rad * r / t,
        sigma2=sigma2,
        kz=h4 / (design.tau_z_s * (lugre.sigma0_Nm_per_rad * r / t) ** 2),
        gamma_d=h4 / design.tau_d_s,
        gamma_mu=h4 / (design.tau_mu_s * fc * fc),
        gamma_v=h4 / (design.tau_v_s * (sigma2 * w_v) ** 2),
        tb=tb,
        tb_loss=(1 / eta - 1) * tb,
        tb_band=max(1.0, round(design.loss_band_m_s / M_PER_INC)),
        z_max=lugre.static_Nm / lugre.sigma0_Nm_per_rad / r,
        mu_bounds=design.mu_bounds,
        v_bounds=design.v_bounds,
        d_max=design.d_max_permille,
        phi_max=design.phi_torque_permille / (h2 * h4),
        torque_limit_permille=design.torque_limit_permille,
    )


def to_config(g: BacksteppingGains) -> BacksteppingConfig:
    """The firmware's integer configuration for gains g (firmware/backstepping.py)."""
    dt = g.dt_s

    def q(value: float, bits: int) -> int:
        return round(value * (1 << bits))

    return BacksteppingConfig(
        round(dt * 1e6),
        q(g.j, 32),
        q(g.h1, 16),
        q(g.h2, 16),
        q(g.k_e, 32),
        q(g.h4, 32),
        q(g.fc, 16),
        q(g.fs, 16),
        round(g.ws),
        q(g.sigma0, 12),
        q(g.sigma1, 32),
        q(g.sigma2, 32),
        q(g.kz, 32),
        q(g.gamma_d * dt, 32),
        q(g.gamma_mu * dt, 56),
        q(g.gamma_v * dt, 56),
        q(g.tb, 32),
        q(g.tb_loss, 32),
        round(g.tb_band),
        q(g.z_max, 16),
        q(g.mu_bounds[0], 24),
        q(g.mu_bounds[1], 24),
        q(g.v_bounds[0], 24),
        q(g.v_bounds[1], 24),
        q(g.d_max, 16),
        round(g.phi_max * 1e6),
        g.torque_limit_permille,
    )


def design_backstepping(
    params: RodParams | None = None,
    design: BacksteppingDesign | None = None,
    cycle_us: int = units.DEFAULT_CYCLE_US,
) -> BacksteppingConfig:
    return to_config(design_gains(params, design, cycle_us))
