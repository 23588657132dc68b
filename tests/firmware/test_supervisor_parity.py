"""Bit-exact parity of the supervisor's posture and plausibility monitors, CPython vs MicroPython.

A scripted sequence of measurements (a trunk moving through flexion with lateral flexion and
rotation, load cells with dither, one rod's encoder freezing and a torque sign flip late in
the run) goes through the whole Supervisor (check, limit, categories, reset evaluation); every
figure it produces each cycle is printed and compared.
"""

from mpy_parity import assert_script_parity

SCRIPT = """
from firmware.cycle import RodMeasurements
from firmware.fxmath import sin_q30
from firmware.kinematics import ik_um
from firmware.supervisor import Supervisor, SupervisorConfig
from protocol import cia402, units

sup = Supervisor(SupervisorConfig(3000))
for k in range(160):
    s = sin_q30(k * 15000)
    posture = ((s * 150000) >> 30, (s * 700000) >> 30, -(s * 200000) >> 30)
    meas = RodMeasurements()
    meas.sample_us = 1000000 + 2000 * k
    meas.state = [cia402.OPERATION_ENABLED] * 4
    meas.fresh = [True] * 4
    meas.heartbeat_age_us = [5000] * 4
    meas.position_inc = [units.rod_length_um_to_inc(x) for x in ik_um(*posture)]
    if k >= 120:
        meas.position_inc[1] = 1000000  # frozen
    meas.force_dN = [(k * (3 + 2 * r)) % 11 - 5 + 400 for r in range(4)]
    if k % 10 == 9:
        meas.tpdo2_fresh = [True] * 4
        meas.velocity_actual_inc_s = [40000, -40000, 30000, -30000]
        t = 150 if k < 100 else -150
        meas.torque_actual_permille = [150, t, 150, 150]
    code = sup.check(meas)
    torques = [150, 150, 150, 150]
    sup.limit(torques, meas)
    p = sup.posture
    q = sup.plausibility
    print(k, code, sup.stop_rod, p.posture_urad, p.residual_um, p.rom_q30, p.axis_over,
          q.same_force, q.same_position, q.torque_error_permille, q.force_error_dN,
          sup.categories, [sup.stop_controlword(r) for r in range(4)], sup.cause_persists(meas))
    if code:
        sup.observe(meas)
        sup.accept_reset(meas)
        sup.restart()
"""


def test_supervisor_monitors_parity():
    out = assert_script_parity(SCRIPT)
    assert len(out) == 160
    codes = {line.split()[1] for line in out}
    assert len(codes) > 1  # the script reaches at least one stop, not only healthy cycles
