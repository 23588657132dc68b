"""Per-rod position controller: PD on the rod position plus feedforward, in integers.

This is the "parallel" (independent) baseline of the paper's comparison: each rod tracks
its own reference with no knowledge of the others. The robust adaptive backstepping
tracker and the synchronisation laws are separate controllers with the same inputs.

    torque = kp (x_ref - x) + kd (v_ref - v)               feedback
           + kv v_ref + ka a_ref + fc sat(v_ref / v_band)  feedforward
    saturated to +-torque_limit

Units: positions in encoder increments (inc), velocities in inc/s, accelerations in
inc/s^2, torque in per mille of the motor's rated torque. Gains are Q24 (per mille per
unit): the products are 64-bit intermediates, rounded half up on the >> 24 and then
saturated, so an error of any size gives a bounded torque. The Coulomb term uses a
boundary layer rather than sgn() so that it does not chatter at v_ref = 0.

Gains are configuration (designed on the host from the plant parameters, see
hostsim/tuning.py); the position and velocity estimate come from the controller's measure
phase (firmware/cycle.py), so the tracker itself keeps no state but its saturation flags.
"""

from firmware.int32 import clamp
from protocol import ids

N = ids.N_RODS
GAIN_Q = 24
GAIN_HALF = 1 << (GAIN_Q - 1)


class RodPdConfig:
    def __init__(
        self,
        kp_permille_per_inc_q24,
        kd_permille_per_inc_s_q24,
        kv_permille_per_inc_s_q24,
        ka_permille_per_inc_s2_q24,
        coulomb_permille,
        coulomb_band_inc_s,
        torque_limit_permille,
    ):
        if coulomb_band_inc_s <= 0:
            raise ValueError("coulomb_band_inc_s must be positive")
        if not 0 <= torque_limit_permille <= 32767:
            raise ValueError("torque_limit_permille must be 0..32767")
        self.kp_permille_per_inc_q24 = kp_permille_per_inc_q24
        self.kd_permille_per_inc_s_q24 = kd_permille_per_inc_s_q24
        self.kv_permille_per_inc_s_q24 = kv_permille_per_inc_s_q24
        self.ka_permille_per_inc_s2_q24 = ka_permille_per_inc_s2_q24
        self.coulomb_permille = coulomb_permille
        self.coulomb_band_inc_s = coulomb_band_inc_s
        self.torque_limit_permille = torque_limit_permille

    def new(self):
        """The stateful tracker this configuration describes."""
        return ParallelPd(self)


def pd_torque_permille(c, ref_inc, vref_inc_s, aref_inc_s2, position_inc, velocity_inc_s):
    """The PD law of one rod with configuration c, unsaturated (per mille)."""
    acc = c.kp_permille_per_inc_q24 * (ref_inc - position_inc)
    acc += c.kd_permille_per_inc_s_q24 * (vref_inc_s - velocity_inc_s)
    acc += c.kv_permille_per_inc_s_q24 * vref_inc_s
    acc += c.ka_permille_per_inc_s2_q24 * aref_inc_s2
    torque = (acc + GAIN_HALF) >> GAIN_Q
    band = c.coulomb_band_inc_s
    return torque + c.coulomb_permille * clamp(vref_inc_s, -band, band) // band


class ParallelPd:
    """Tracker `pd` with synchronisation `parallel`: each rod on its own PD law.

    Tracker interface (what the controller's pipeline calls, every tracker has it):
    `reset(meas)` when a run starts, `update(meas, refs, torques, bias_permille=None)` once
    per cycle in RUN, filling `torques` (four per mille values, within
    +-torque_limit_permille), and the per-rod `saturated` flags of the last update. meas is
    a firmware.cycle.RodMeasurements, refs a firmware.cycle.RodReferences. bias_permille,
    if given, is four per mille values added to each rod's law before the saturation (a
    synchronisation law's torques, firmware/synchronisation.py), so the saturation flags
    see the final command.
    """

    name = "pd"

    def __init__(self, config):
        self.config = config
        self.saturated = [False] * N

    def reset(self, meas):
        for rod in range(N):
            self.saturated[rod] = False

    def update(self, meas, refs, torques, bias_permille=None):
        c = self.config
        limit = c.torque_limit_permille
        for rod in range(N):
            torque = pd_torque_permille(
                c,
                refs.ref_inc[rod],
                refs.vref_inc_s[rod],
                refs.aref_inc_s2[rod],
                meas.position_inc[rod],
                meas.velocity_inc_s[rod],
            )
            if bias_permille is not None:
                torque += bias_permille[rod]
            self.saturated[rod] = torque > limit or torque < -limit
            torques[rod] = clamp(torque, -limit, limit)
