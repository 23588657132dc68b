"""The controller node gives the same frames, bit for bit, on CPython and MicroPython.

Inputs are recorded from a lockstep run (boot, enable, tracking), replayed into a fresh
controller by tests/mpy_controller_replay.py under the `micropython` binary, and compared
with what the controller did in the run.
"""

import json
import shutil
import subprocess

import pytest
from repo_paths import ROOT

from hostsim.controller_replay import record_controller_run, tracker_spec
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import LUMBAR_RAMP_US, lumbar, rod_exercise

MICROPYTHON = shutil.which("micropython")


def replay_on_micropython(tmp_path, spec):
    """Run tests/mpy_controller_replay.py on a recorded spec under MicroPython; its outputs."""
    path = tmp_path / "events.json"
    path.write_text(json.dumps(spec))
    proc = subprocess.run(
        [
            MICROPYTHON,
            "-X",
            "heapsize=64M",
            str(ROOT / "tests" / "mpy_controller_replay.py"),
            str(ROOT),
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _record(scenario, duration_s, tracker="pd", sync="parallel"):
    runner = LockstepRunner(
        scenario, RunConfig(duration_s=duration_s, seed=5, tracker=tracker, sync=sync)
    )
    ctrl = runner.controller
    events, outputs = record_controller_run(runner)
    outputs.append(
        [ctrl.cycles_run, ctrl.phase, ctrl.ref_um, ctrl.torque_permille, ctrl.stale_rods]
    )
    ref = ctrl.config.reference
    spec = {
        **tracker_spec(ctrl.config.tracker, tracker),
        "reference": (
            ["rod_moves", [[s.repeat, [list(m) for m in s.moves]] for s in ref.sequences]]
            if hasattr(ref, "sequences")
            else ["lumbar", LUMBAR_RAMP_US]
        ),
        "cycle_us": ctrl.config.cycle_us,
        "events": events,
    }
    return spec, outputs


@pytest.mark.timeout(300)
@pytest.mark.skipif(MICROPYTHON is None, reason="micropython binary not installed")
@pytest.mark.parametrize(
    "scenario, sync",
    [(rod_exercise, "parallel"), (lumbar, "parallel"), (lumbar, "mean_deviation_coupling")],
    ids=["rod-moves", "lumbar", "lumbar-mean-deviation"],
)
def test_controller_replay_is_bit_exact_on_micropython(tmp_path, scenario, sync):
    spec, outputs = _record(scenario(), 1.0, sync=sync)
    assert outputs[-1][1] == 2  # the recording reached RUN
    if sync != "parallel":
        assert spec["sync"][0] == "MeanDeviationCouplingConfig"
    replayed = replay_on_micropython(tmp_path, spec)
    assert len(replayed) == len(outputs)
    for i, (a, b) in enumerate(zip(outputs, replayed, strict=True)):
        assert a == b, f"step {i} differs"


@pytest.mark.timeout(300)
@pytest.mark.skipif(MICROPYTHON is None, reason="micropython binary not installed")
@pytest.mark.parametrize("sync", ["parallel", "mean_deviation_coupling"])
def test_controller_with_backstepping_is_bit_exact_on_micropython(tmp_path, sync):
    # past the start ramp's first second, so the rods move and every law runs
    spec, outputs = _record(lumbar(), 1.5, tracker="backstepping", sync=sync)
    assert outputs[-1][1] == 2
    assert "backstepping" in spec and (sync == "parallel") == (spec["sync"] is None)
    replayed = replay_on_micropython(tmp_path, spec)
    assert len(replayed) == len(outputs)
    for i, (a, b) in enumerate(zip(outputs, replayed, strict=True)):
        assert a == b, f"step {i} differs"
