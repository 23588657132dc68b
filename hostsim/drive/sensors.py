"""The emulated drive's sensors: what it measures of its motor and rod, in the units it sends.

Each sensor turns a true quantity of the plant (SI: rad, rad/s, N m, N) into the integer
its object carries, saturated at that object's range, and keeps its last output (`last`,
None before the first reading):

    Encoder         motor angle (rad)  -> position actual value 0x6064 (inc), floored
                    like a counter: whole increments passed, int32
    VelocitySensor  motor speed (rad/s) -> velocity actual value 0x606C (inc/s), rounded, int32
    TorqueSensor    motor torque (N m) -> torque actual value 0x6077 (per mille of the
                    rated torque), rounded, int16
    LoadCell        rod force (N, compression positive) -> rod force 0x2010 (0.1 N), with a
                    fixed bias drawn once at construction and Gaussian noise on every
                    reading, both from the load cell's own random stream; less the tare
                    (0x2012, 0.1 N) the drive passes in; int16

A reading is taken when `read` is called: the drive (hostsim/drive/node.py) reads at its SYNC
latch and on an SDO upload. The load cell draws one noise sample per reading.

Fault hook, for host-side sensor fault injection: `fault` is None for a healthy sensor, or
a callable `fault(value, sensor) -> int` that replaces the healthy reading. `value` is the
healthy reading in the sensor's output unit before saturation (the output range bounds a
faulty signal too); `sensor.last` is the previous output (what a frozen sensor repeats).
The load cell draws its noise whether or not a fault is set, so a fault does not shift the
run's random stream.
"""

import math

import numpy as np

from protocol.pdo import I16_MAX, I16_MIN, I32_MAX, I32_MIN


class Sensor:
    """What every sensor has: an output range, the fault hook and the last output."""

    minimum = I32_MIN
    maximum = I32_MAX

    def __init__(self):
        self.fault = None
        self.last: int | None = None

    def _output(self, value: int) -> int:
        if self.fault is not None:
            value = self.fault(value, self)
        value = max(self.minimum, min(self.maximum, value))
        self.last = value
        return value


class Encoder(Sensor):
    """Motor angle -> increments (0x6064): a counter of whole increments, so floored."""

    def __init__(self, inc_per_rev: int):
        super().__init__()
        self.inc_per_rev = inc_per_rev

    def read(self, angle_rad: float) -> int:
        return self._output(math.floor(angle_rad * self.inc_per_rev / (2 * math.pi)))


class VelocitySensor(Sensor):
    """Motor speed -> inc/s (0x606C), rounded to the nearest increment per second."""

    def __init__(self, inc_per_rev: int):
        super().__init__()
        self.inc_per_rev = inc_per_rev

    def read(self, speed_rad_s: float) -> int:
        return self._output(round(speed_rad_s * self.inc_per_rev / (2 * math.pi)))


class TorqueSensor(Sensor):
    """Motor torque -> per mille of the rated torque (0x6077, 0x6076), rounded."""

    minimum = I16_MIN
    maximum = I16_MAX

    def __init__(self, rated_torque_Nm: float):
        super().__init__()
        self.rated_torque_Nm = rated_torque_Nm

    def read(self, torque_Nm: float) -> int:
        return self._output(round(torque_Nm / self.rated_torque_Nm * 1000))


NOISE_BATCH = 64


class LoadCell(Sensor):
    """Rod force -> 0.1 N (0x2010) with a fixed bias and per-reading noise, less the tare.

    rng is the load cell's own stream: the bias is its first draw, then one draw per
    reading while noise_sd_N > 0.
    """

    minimum = I16_MIN
    maximum = I16_MAX

    def __init__(self, rng: np.random.Generator, noise_sd_N: float, bias_sd_N: float):
        super().__init__()
        self.rng = rng
        self.noise_sd_N = noise_sd_N
        self.bias_N = bias_sd_N * float(rng.standard_normal())
        self._noise: list[float] = []  # the next draws, last first

    def read(self, force_N: float, tare_dN: int = 0) -> int:
        force_N = force_N + self.bias_N
        if self.noise_sd_N > 0:
            noise = self._noise
            if not noise:
                # drawn NOISE_BATCH at a time: the same numbers as one by one, for a
                # fraction of the cost of a scalar draw each (nothing else uses this rng)
                noise.extend(reversed(self.rng.standard_normal(NOISE_BATCH).tolist()))
            force_N += self.noise_sd_N * noise.pop()
        return self._output(round(force_N * 10) - tare_dN)
