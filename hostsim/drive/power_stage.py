"""The drive's power stage: closed current loop, current limit and bus-voltage limit.

Owned by an emulated drive, integrated by the plant at its sub-step (the inner loops of a
real drive run at tens of kHz, far faster than the 500 Hz bus cycle). Units: A, V, rad/s, s.

- The closed current loop is first order with the stated bandwidth; the update is exact
  for a reference held over the sub-step: i+ = i_ref + (i - i_ref) exp(-h / tau).
- The current limit clamps the reference.
- The bridge cannot apply more than the bus voltage: with back-EMF Ke w and resistance Ra,
  the reachable current lies in [(-Vbus - Ke w) / Ra, (Vbus - Ke w) / Ra]
  (armature inductance is inside the loop's time constant).
- Modes: TORQUE follows the reference; BRAKE (quick stop, halt and fault reactions) runs a
  proportional speed loop on a speed reference that ramps from the speed at the start of
  braking to zero at the commanded deceleration (0x6085), within the current limit, and
  once the ramp is at zero holds with a PI loop (the integral of the speed error is the
  angle moved since: `hold_gain_A_per_rad`, its share bounded by the current limit), so a
  held rod stays where it stopped instead of creeping under a steady load; OFF
  leaves the bridge open: current decays with the loop and the bridge never drives
  against the motor.
- Polarity (`polarity`, +1; host-side fault injection sets -1, hostsim/faults/): a motor
  runaway, as a swapped phase or a commutation offset of 180 deg makes it. The current the
  bridge drives is the opposite of every reference, in TORQUE and in BRAKE alike (the
  braking speed loop then pushes the motor faster instead of slowing it); only OFF, which
  opens the bridge, stops it. The current loop and the limits act as before.
"""

import math

from hostsim.plant.params import MotorParams, PowerStageParams

OFF = 0
TORQUE = 1
BRAKE = 2


class PowerStage:
    def __init__(self, params: PowerStageParams, motor: MotorParams):
        self.params = params
        self.motor = motor
        self.tau_s = 1.0 / (2 * math.pi * params.current_loop_bandwidth_Hz)
        self.mode = OFF
        self.current_ref_A = 0.0
        self.current_A = 0.0
        self.limited = False
        self.current_limit_A = params.current_limit_A  # the drive may lower it (0x6073)
        self.polarity = 1  # -1: runaway, the bridge drives the opposite of the reference
        self.brake_speed_ref = 0.0
        self.hold_angle_rad = 0.0  # BRAKE at rest: angle moved since the ramp reached zero
        self.brake_decel_rad_s2 = 0.0
        self._h_cached = -1.0
        self._decay = 0.0

    def command_torque(self, torque_Nm: float) -> None:
        self.mode = TORQUE
        self.set_current_reference(torque_Nm / self.motor.torque_constant_Nm_per_A)

    def set_current_reference(self, current_A: float) -> None:
        limit = self.current_limit_A
        self.limited = abs(current_A) > limit
        self.current_ref_A = max(-limit, min(limit, current_A))

    def brake(self, speed_rad_s: float, decel_rad_s2: float) -> None:
        """Start (or keep) braking from speed_rad_s at decel_rad_s2 (> 0)."""
        if self.mode != BRAKE:
            self.mode = BRAKE
            self.brake_speed_ref = speed_rad_s
            self.hold_angle_rad = 0.0
        self.brake_decel_rad_s2 = decel_rad_s2

    def off(self) -> None:
        self.mode = OFF
        self.current_ref_A = 0.0
        self.limited = False

    def step(self, speed_rad_s: float, h_s: float) -> float:
        """Advance the current over h_s at motor speed speed_rad_s; returns the current."""
        if h_s != self._h_cached:
            self._h_cached = h_s
            self._decay = math.exp(-h_s / self.tau_s)
        if self.mode == BRAKE:
            step = self.brake_decel_rad_s2 * h_s
            v_ref = self.brake_speed_ref
            v_ref = max(0.0, v_ref - step) if v_ref > 0.0 else min(0.0, v_ref + step)
            self.brake_speed_ref = v_ref
            lim = self.current_limit_A
            ref = self.params.brake_gain_A_s_per_rad * (v_ref - speed_rad_s)
            if v_ref == 0.0:  # holding: integrate the angle moved, bounded (anti-windup)
                ki = self.params.hold_gain_A_per_rad
                bound = lim / ki if ki > 0.0 else 0.0
                held = self.hold_angle_rad - speed_rad_s * h_s
                self.hold_angle_rad = max(-bound, min(bound, held))
                ref += ki * self.hold_angle_rad
            ref = max(-lim, min(lim, ref))
        else:
            ref = self.current_ref_A
        if self.polarity < 0:
            ref = -ref
        i = ref + (self.current_A - ref) * self._decay
        ra = self.motor.resistance_ohm
        emf = self.motor.back_emf_V_s_per_rad * speed_rad_s
        vbus = self.params.bus_voltage_V
        i_hi = (vbus - emf) / ra
        i_lo = (-vbus - emf) / ra
        if i > i_hi:
            i = i_hi
            self.limited = True
        elif i < i_lo:
            i = i_lo
            self.limited = True
        if self.mode == OFF and i * self.current_A <= 0.0:
            i = 0.0  # an open bridge lets the current die out, it never reverses it
        self.current_A = i
        return i
