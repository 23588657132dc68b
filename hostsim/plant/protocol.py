"""The plant contract: what the emulated drives and the runner may call on a plant.

Host-only, typing only (nothing here runs in the simulation). Units: SI (rad, rad/s, m, N,
N m, s), time in integer microseconds. Rods are numbered 0..3.

`Plant` is what every plant provides (hostsim/plant/independent.py IndependentRodPlant,
hostsim/plant/coupled.py CoupledPlant, hostsim/plant/paper_mode.py PaperModePlant); the
drive-facing read-outs are truth, the drives add sensor resolution and noise.
`PosturePlant` adds the platform posture (the coupled and the paper-mode plant);
`PlatformPlant` the coupled plant's platform read-outs, which the runner uses when present
(`hasattr(plant, "platform_truth")`). tests/hostsim/test_plant_protocol.py checks every plant
against them, signatures included.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from hostsim.drive.power_stage import PowerStage


@runtime_checkable
class Plant(Protocol):
    now_us: int  # simulated time reached (us)

    def connect_power_stage(self, rod: int, stage: PowerStage) -> None:
        """The drive's power stage whose current drives rod's motor (integrated per sub-step)."""

    def set_shaft_friction(self, rod: int, friction) -> None:
        """A `step(w, h) -> torque` friction object for rod's shaft; None: Coulomb + viscous."""

    def set_holding_brake(self, rod: int, engaged: bool = True) -> None:
        """Engage (or release) an ideal holding brake on rod's motor shaft."""

    def set_external_force(self, rod: int, force_N: float) -> None:
        """An external push on rod (N, compression positive) from now on; 0 removes it."""

    def advance_to(self, t_us: int) -> None:
        """Integrate up to t_us; a no-op if already there, never back in time."""

    def motor_angle_rad(self, rod: int) -> float:
        """Motor angle, 0 at the retracted end of the stroke."""

    def motor_speed_rad_s(self, rod: int) -> float: ...

    def rod_length_m(self, rod: int) -> float:
        """Actuator length (what the encoder measures)."""

    def rod_force_N(self, rod: int) -> float:
        """Load-cell force on the rod, compression positive."""

    def motor_torque_Nm(self, rod: int) -> float:
        """Torque constant times the power stage's present current."""

    def truth(self, rod: int) -> dict:
        """Extremes so far: min_length_mm, max_length_mm, peak_force_N, peak_torque_mNm."""


@runtime_checkable
class PosturePlant(Plant, Protocol):
    def posture_rad(self) -> tuple[float, float, float]:
        """Platform posture (alpha, beta, gamma), R = Rz(alpha) Ry(beta) Rx(gamma)."""


@runtime_checkable
class PlatformPlant(PosturePlant, Protocol):
    def platform_truth(self) -> dict:
        """Platform extremes: min/max posture (deg), internal force (N), peak rate (rad/s)."""

    def angular_velocity_rad_s(self, frame: str = "body") -> tuple[float, float, float]: ...

    def rod_forces_N(self) -> tuple[float, float, float, float]: ...

    def internal_force_N(self) -> float:
        """The rod forces' null-space component (N, positive squeezes the wearer)."""
