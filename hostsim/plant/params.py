"""Physical parameters of the plant and drives, in SI units, with their sources.

Motor: maxon RE 30, 48 V, order number 310009 (maxon catalogue data sheet).
Screw: 2 mm lead, efficiency 0.9, direct drive (DESIGN.md section 6).
Rod: 165 to 335 mm (stroke 170 mm), protocol/units.py holds the same numbers for the bus.
Load: the wearer's trunk (de Leva 1996 estimates, DESIGN.md section 6) seen by one rod
as an independent equivalent mass and damper. The default geometry's rods have moment
arms about O of 41 mm in flexion, 69 mm laterally and 51 mm axially
(hostsim/plant/coupled.py's moment map at neutral); in flexion, the motion that dominates,
trunk inertia 3.6 kg m^2 and passive damping 28 N m s/rad shared by four rods give
3.6 / (4 * 0.041^2) = 535 kg and 28 / (4 * 0.041^2) = 4160 N s/m. The coupled plant
replaces this with the platform dynamics (TrunkParams: the trunk it and
hostsim/plant/paper_mode.py share).
"""

import math
from dataclasses import dataclass, field

from protocol import units

FLEXION_MOMENT_ARM_M = 0.041


@dataclass(frozen=True)
class MotorParams:
    resistance_ohm: float = 2.45
    inductance_H: float = 0.513e-3
    torque_constant_Nm_per_A: float = 53.8e-3
    # speed constant 178 rpm/V -> 1 / (178 * 2 pi / 60) = 0.0537 V s/rad
    back_emf_V_s_per_rad: float = 0.0537
    rotor_inertia_kg_m2: float = 3.47e-6
    nominal_current_A: float = 1.74
    stall_torque_Nm: float = 1.05
    max_speed_rad_s: float = 12000 * 2 * math.pi / 60


@dataclass(frozen=True)
class ScrewParams:
    lead_m: float = units.SCREW_LEAD_UM * 1e-6
    efficiency: float = 0.9

    @property
    def m_per_rad(self) -> float:
        return self.lead_m / (2 * math.pi)


@dataclass(frozen=True)
class FrictionParams:
    """Coulomb plus viscous friction at the motor shaft: the plants' built-in friction, used
    with `--friction coulomb`; the default is the LuGre model of hostsim/plant/friction.py.

    Fc and the viscous coefficient are the Coulomb level and sigma_2 of the LuGre estimate
    for this drive (10 mNm, 2e-5 N m s/rad; docs/plant.md).
    """

    coulomb_Nm: float = 10e-3
    viscous_Nm_s_per_rad: float = 2e-5


@dataclass(frozen=True)
class RodLoadParams:
    """Independent load on one rod: F = m x'' + c x' + k (x - x_rest) + F0 (compression +)."""

    mass_kg: float = 3.6 / (4 * FLEXION_MOMENT_ARM_M**2)
    damping_N_s_per_m: float = 28.0 / (4 * FLEXION_MOMENT_ARM_M**2)
    stiffness_N_per_m: float = 0.0
    preload_N: float = 0.0
    rest_length_m: float = 0.27157


@dataclass(frozen=True)
class EndStopParams:
    """Mechanical end stops of the rod: a stiff spring-damper beyond the stroke."""

    min_length_m: float = units.ROD_MIN_LENGTH_UM * 1e-6
    max_length_m: float = units.ROD_MAX_LENGTH_UM * 1e-6
    stiffness_N_per_m: float = 5e7
    damping_N_s_per_m: float = 2e4


@dataclass(frozen=True)
class PowerStageParams:
    """The drive's current loop and bridge: first-order closed current loop, limits."""

    current_loop_bandwidth_Hz: float = 2000.0
    bus_voltage_V: float = 48.0
    # peak current: three times nominal, a usual short-term rating for this motor class
    current_limit_A: float = 3 * 1.74
    # quick-stop braking: gain of the inner speed loop that follows the deceleration ramp
    brake_gain_A_s_per_rad: float = 0.05
    # ... and, once the ramp has reached zero, its integral gain: the hold is a PI speed loop
    # (a position hold), so a held rod does not creep under the trunk's weight. 1 A/rad with
    # the 0.05 A s/rad above: slow pole about 20 rad/s, damping about 2 for the rotor plus the
    # trunk's reflected inertia (7.5e-6 kg m^2)
    hold_gain_A_per_rad: float = 1.0


@dataclass(frozen=True)
class RodParams:
    motor: MotorParams = field(default_factory=MotorParams)
    screw: ScrewParams = field(default_factory=ScrewParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    load: RodLoadParams = field(default_factory=RodLoadParams)
    stops: EndStopParams = field(default_factory=EndStopParams)

    @property
    def reflected_inertia_kg_m2(self) -> float:
        """Motor-side inertia of rotor plus load."""
        p = self.screw.m_per_rad
        return self.motor.rotor_inertia_kg_m2 + self.load.mass_kg * p * p

    @property
    def rod_side_mass_kg(self) -> float:
        """Equivalent mass at the rod that the position controller sees."""
        p = self.screw.m_per_rad
        return self.reflected_inertia_kg_m2 / (p * p)

    @property
    def rod_side_damping_N_s_per_m(self) -> float:
        p = self.screw.m_per_rad
        viscous = self.friction.viscous_Nm_s_per_rad / (p * p)
        return self.load.damping_N_s_per_m + viscous


@dataclass(frozen=True)
class TrunkParams:
    """Waist platform plus the wearer's upper body, rotating about O (body-frame values).

    Used by hostsim/plant/coupled.py (the platform dynamics) and hostsim/plant/paper_mode.py
    (the inverse dynamics); the model and the sources of the numbers are in coupled.py's
    docstring and docs/plant.md. muscle_share 0.75: the wearer's muscles hold three quarters
    of the upper body's gravity moment, the device a quarter (docs/plant.md).
    """

    inertia_kg_m2: tuple[float, float, float] = (3.7, 3.6, 0.6)  # x lateral, y flexion, z axial
    mass_kg: float = 40.0
    com_m: tuple[float, float, float] = (0.0, 0.0, 0.2)
    gravity_m_s2: float = 9.81
    muscle_share: float = 0.75  # share of the gravity moment the wearer's muscles hold
    damping_Nm_s_per_rad: tuple[float, float, float] = (28.0, 28.0, 28.0)
    stiffness_Nm_per_rad: tuple[float, float, float] = (15.0, 15.0, 15.0)

    @property
    def gravity_weight_N(self) -> float:
        """The part of the upper body's weight that acts on the platform model."""
        return (1.0 - self.muscle_share) * self.mass_kg * self.gravity_m_s2


RATED_TORQUE_NM = units.RATED_TORQUE_MNM * 1e-3
