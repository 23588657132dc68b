"""End to end: the README's main command, `exohil run` on the built-in default, held to
thresholds (DESIGN.md section 9)."""

import json
import shutil
import subprocess
import sys

import pytest


@pytest.mark.timeout(300)
def test_default_run_meets_its_thresholds():
    exe = shutil.which("exohil")
    cmd = [exe] if exe else [sys.executable, "-m", "hostsim.cli"]
    proc = subprocess.run(
        cmd + ["run", "--json", "--no-progress"], capture_output=True, text=True, timeout=280
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["scenario"] == "lumbar" and out["sim_time_s"] == 25.0
    assert out["controller_phase"] == "RUN" and out["faults"] == [] and not out["interrupted"]
    # the SYNC counter byte's stuff bits move its delivery by up to 10 us
    assert 1990 <= out["bus"]["sync_period_us_min"] <= 2000 <= out["bus"]["sync_period_us_max"]
    assert out["bus"]["sync_period_us_max"] <= 2010
    assert out["bus"]["rejected_frames"] == 0
    assert 40.0 < out["bus"]["load_pct"] < 52.0
    assert out["plant"] == "coupled"
    for rod in out["rods"]:
        assert rod["rms_error_mm"] < 0.5
        assert rod["max_error_mm"] < 1.2
        # the lumbar preset's rods run 233..306 mm, inside the 165..335 mm stroke
        assert 230.0 < rod["min_length_mm"] < rod["max_length_mm"] < 310.0
        assert rod["peak_torque_mNm"] < 94.0  # within the motor's rated torque
    # the lumbar preset's reference: flexion 30, extension 12.5, lateral 12.5 and rotation
    # 10 deg each side, within one 20 s period after the 5 s start
    ref = out["reference_posture"]
    assert ref["max_deg"] == pytest.approx([10.0, 30.0, 12.5], abs=0.1)
    assert ref["min_deg"] == pytest.approx([-10.0, -12.5, -12.5], abs=0.1)
    # the wearer's trunk follows: the straps sag a few degrees (PD baseline: 3.4 max, 1.7 rms)
    platform = out["platform"]
    assert platform["posture_error_deg"]["max"] < 5.0
    assert platform["posture_error_deg"]["rms"] < 2.5
    assert platform["max_posture_deg"][1] > 27.0 and platform["min_posture_deg"][1] < -10.0
    assert platform["peak_internal_force_N"] < 20.0  # the rods do not fight
    # all three rotations are exercised: some rod shortens by more than 35 mm
    assert min(r["min_length_mm"] for r in out["rods"]) < 271.57 - 35
