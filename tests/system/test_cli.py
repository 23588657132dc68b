"""The `exohil` command line: JSON keys, one-line usage errors, logs."""

import json
import subprocess
import sys

import pytest

from hostsim.cli import main as cli

ROD_KEYS = {
    "rms_error_mm",
    "max_error_mm",
    "peak_torque_mNm",
    "min_length_mm",
    "max_length_mm",
    "peak_force_N",
}
BUS_KEYS = {"frames", "load_pct", "sync_period_us_min", "sync_period_us_max"}


def test_run_json_has_the_documented_keys(capsys, tmp_path):
    log = tmp_path / "run.log"
    assert cli.main(["run", "--duration", "0.5", "--json", "--log", str(log)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"sim_time_s", "wall_time_s", "realtime_factor", "rods", "bus", "faults"} <= set(out)
    assert out["sim_time_s"] == 0.5
    assert len(out["rods"]) == 4 and all(set(r) >= ROD_KEYS for r in out["rods"])
    assert set(out["bus"]) >= BUS_KEYS
    assert out["faults"] == []
    assert out["log"]["frames"] == out["bus"]["frames"]
    assert log.read_text().count("\n") == out["bus"]["frames"]
    assert out["plant"] == "coupled"
    assert set(out["platform"]) >= {"min_posture_deg", "max_posture_deg", "posture_error_deg"}
    assert set(out["controller"]) >= {"phase", "cycles", "stale_rods", "overruns", "stop_code"}


def test_run_prints_a_summary_table(capsys):
    assert cli.main(["run", "--duration", "0.3", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "rms err mm" in text and "real-time factor" in text and "faults: none" in text


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["run", "--duration", "-2"], "positive"),
        (["run", "--duration", "abc"], "not a number"),
        (["run", "--seed", "x"], "seed"),
        (["run", "--seed", "-1"], "non-negative"),
        (["run", "--log", "/no/such/dir/x.log"], "directory does not exist"),
        (["run", "--log", "out.xyz"], "unsupported log format"),
        (["run", "--log", "/proc/no.log"], "cannot write log"),
        (["run", "--bitrate", "5"], "bitrate"),
        (["run", "--mirror", "udp_multicast:239.0.0.1"], "refused"),
        (["run", "--frobnicate"], "unrecognized"),
        (["run", "--tracker", "lqr"], "invalid choice"),
        ([], "a command is required"),
    ],
)
def test_bad_arguments_get_one_line_and_status_2(capsys, argv, fragment):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("exohil: error: ")
    assert fragment in err


@pytest.mark.timeout(120)
def test_console_script_runs_end_to_end():
    proc = subprocess.run(
        [sys.executable, "-m", "hostsim.cli", "run", "--duration", "0.4", "--json"],
        capture_output=True,
        text=True,
        timeout=100,
    )
    assert proc.returncode == 0, proc.stderr
    # SYNC is measured where it is delivered: its counter byte changes its stuff bits
    # from cycle to cycle (up to 10 bits at 1 Mbit/s), nothing else moves it
    assert 2000 <= json.loads(proc.stdout)["bus"]["sync_period_us_max"] <= 2000 + 10


def test_mirror_to_a_python_can_virtual_bus(capsys):
    import can

    with can.Bus(interface="virtual", channel="exohil-test-mirror") as reader:
        assert (
            cli.main(
                ["run", "--duration", "0.1", "--json", "--mirror", "virtual:exohil-test-mirror"]
            )
            == 0
        )
        frames = json.loads(capsys.readouterr().out)["bus"]["frames"]
        got = 0
        while reader.recv(timeout=0) is not None:
            got += 1
    assert got == frames


@pytest.mark.timeout(120)
@pytest.mark.parametrize("suffix", [".log", ".blf"])
def test_interrupted_run_leaves_a_complete_readable_log(tmp_path, suffix):
    import signal
    import time

    import can

    log = tmp_path / ("run" + suffix)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hostsim.cli",
            "run",
            "--duration",
            "600",
            "--json",
            "--no-progress",
            "--log",
            str(log),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not log.exists() or log.stat().st_size < 50_000):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    result = json.loads(out)
    assert result["interrupted"] is True
    assert 0 < result["sim_time_s"] < 600
    messages = list(can.LogReader(str(log)))
    assert len(messages) == result["bus"]["frames"] == result["log"]["frames"]


def test_coupled_plant_parameters_from_the_command_line(capsys):
    argv = [
        "run",
        "--plant",
        "coupled",
        "--muscle-share",
        "0.9",
        "--strap-stiffness",
        "50000",
        "--duration",
        "8",
        "--json",
        "--no-progress",
    ]
    assert cli.main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    platform = out["platform"]
    # held within the range of motion (the reference peaks at 54 deg of flexion later)
    assert platform["min_posture_deg"][1] > -30.0 and platform["max_posture_deg"][1] < 60.0
    assert platform["peak_internal_force_N"] < 100.0
    assert all(rod["rms_error_mm"] < 3.0 for rod in out["rods"])


def test_coupled_plant_options_need_the_coupled_plant(capsys):
    assert cli.main(["run", "--plant", "independent", "--muscle-share", "0.9"]) == 2
    assert "apply to --plant coupled" in capsys.readouterr().err


def test_budget_limit_default_is_protocol_budgets():
    from hostsim.cli import budget as cli_budget
    from protocol import budget

    assert cli_budget.DEFAULT_LIMIT_PCT == budget.DEFAULT_LIMIT_PCT


@pytest.mark.timeout(60)
def test_run_imports_only_what_it_needs():
    # start-up is CPU time (docs/bench.md): python-can, scipy, cantools, the budget's
    # fractions and importlib.metadata load only for the commands and options using them
    code = (
        "import sys, contextlib, io\n"
        "from hostsim.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['run', '--duration', '0.05']) == 0\n"
        "heavy = ['can', 'scipy', 'cantools', 'fractions', 'importlib.metadata', 'tqdm']\n"
        "print([m for m in heavy if m in sys.modules])\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
