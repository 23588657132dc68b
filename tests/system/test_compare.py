"""`exohil compare` (hostsim/compare.py, hostsim/cli/compare.py) and its Figures 9-12, and
`exohil run --sync`, on short lockstep runs."""

import json

import pytest

from hostsim import compare
from hostsim.cli import main as cli

STRATEGY_NAMES = {
    "pd_baseline",
    "parallel",
    "master_slave",
    "relative_coupling",
    "deviation_coupling",
    "mean_deviation_coupling",
}
ISSUE_KEYS = {
    "rms_tracking_error_mm",
    "max_tracking_error_mm",
    "rms_sync_error_mm",
    "max_sync_error_mm",
    "posture_error_deg",
    "peak_internal_force_N",
}
DURATION = "1.5"  # the push comes at 0.75 s for 0.3 s


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    pytest.importorskip("matplotlib")
    out = tmp_path_factory.mktemp("compare") / "figures"
    argv = ["compare", "--tracker", "pd", "--duration", DURATION, "--json", "--no-progress"]
    return argv, out


@pytest.mark.timeout(300)
def test_compare_json_has_every_strategy_and_the_issue_keys(compared, capsys):
    argv, out = compared
    capsys.readouterr()
    assert cli.main([*argv, "--plot", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["strategies"]) == STRATEGY_NAMES
    assert result["disturbance"] == "push:2@750ms+300ms:100N"
    for name, entry in result["strategies"].items():
        assert set(entry) >= ISSUE_KEYS, name
        assert entry["stopped_runs"] == 0, name
        for key in ISSUE_KEYS:
            assert entry[key] is not None and entry[key] >= 0, (name, key)
        assert entry["electrical_energy_J"] > 0
    s = result["strategies"]
    assert s["parallel"]["same_run_as"] == "pd_baseline"
    assert s["mean_deviation_coupling"]["tracker"] == "pd+mean_deviation_coupling"
    # the push on rod 2 is what the couplings share out: each of them lowers e1 - e2
    for name in ("relative_coupling", "deviation_coupling", "mean_deviation_coupling"):
        assert s[name]["rms_sync_error_mm"] < s["parallel"]["rms_sync_error_mm"], name
    assert result["ranking_by_rms_sync_error"][0] == "mean_deviation_coupling"
    # the figures, one PNG each, written where --plot said
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "fig09_rod_lengths.png",
        "fig10_rod_forces.png",
        "fig11_tracking_errors.png",
        "fig12_sync_error.png",
    ]
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert result["plots"] == [str(out / n) for n in names]


def test_compare_is_deterministic_for_a_seed():
    combo = compare.Combination("m", "pd", "mean_deviation_coupling")
    push = compare.disturbance(1.0)
    a = compare.run_one("lumbar", "coupled", 3, 1.0, combo, push, keep_traces=True)
    b = compare.run_one("lumbar", "coupled", 3, 1.0, combo, push, keep_traces=True)
    assert a.figures == b.figures
    assert (a.traces["force_N"] == b.traces["force_N"]).all()
    c = compare.run_one("lumbar", "coupled", 4, 1.0, combo, push)
    assert c.figures != a.figures  # the seed matters (sensor noise, friction drift)


def test_fig12_draws_every_strategy_once(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    from hostsim import compare_plot

    result = compare.run_comparison("lumbar", "independent", "pd", [0], 0.6, None)
    drawn = {}

    def keep(self, path, **kwargs):
        drawn[path.rsplit("/", 1)[-1]] = [
            (ax.get_title(), [line.get_label() for line in ax.get_lines()]) for ax in self.axes
        ]

    import matplotlib.figure

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    compare_plot.plot_comparison(result, str(tmp_path))
    curves = [lb for lb in drawn["fig12_sync_error.png"][0][1] if not lb.startswith("_")]
    labels = [label.split()[0] for label in curves]
    # parallel is the baseline's run with tracker pd: drawn once, as pd
    assert labels == [
        "pd",
        "pd+master_slave",
        "pd+relative_coupling",
        "pd+deviation_coupling",
        "pd+mean_deviation_coupling",
    ]
    bottom = drawn["fig12_sync_error.png"][1][1]
    # the tracker's strategies alone, without the baseline that sets the top panel's scale
    assert [lb.split()[0] for lb in bottom if not lb.startswith("_")] == labels[1:]
    fig11 = drawn["fig11_tracking_errors.png"]
    assert [title for title, _ in fig11] == ["pd (PD baseline)", "pd+mean_deviation_coupling"]
    assert all(len(lines) >= 4 for _, lines in fig11)


def test_unknown_tracker_is_one_line_and_exit_2(capsys):
    assert cli.main(["compare", "--tracker", "lqr", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown tracker 'lqr'" in err
    assert cli.main(["compare", "--seeds", "0", "--tracker", "pd"]) == 2
    assert "--seeds" in capsys.readouterr().err


def test_run_sync_selects_the_strategy(capsys):
    argv = ["run", "--duration", "0.4", "--json", "--no-progress", "--plant", "independent"]
    assert cli.main([*argv, "--sync", "relative_coupling"]) == 0
    assert json.loads(capsys.readouterr().out)["controller"]["tracker"] == "pd+relative_coupling"
    assert cli.main([*argv, "--sync", "nope"]) == 2
    assert "--sync" in capsys.readouterr().err


@pytest.mark.parametrize("sync", ["master_slave", "mean_deviation_coupling"])
def test_zero_coupling_gains_run_as_parallel_frame_for_frame(sync, monkeypatch):
    from hostsim import sync_design
    from hostsim.runner import LockstepRunner, RunConfig
    from hostsim.scenario import rod_exercise

    def torques(config):
        runner = LockstepRunner(rod_exercise(), config)
        seen = []

        class Probe:
            def on_control(self, node):
                seen.append((node.tracker.name, list(node.torque_permille)))

        runner.add_probe(Probe())
        runner.run()
        return seen

    plain = torques(RunConfig(duration_s=0.8))
    design = sync_design.design_sync
    monkeypatch.setattr(
        sync_design, "design_sync", lambda *a, **k: design(*a, **k, zero_gains=True)
    )
    zero = torques(RunConfig(duration_s=0.8, sync=sync))
    assert zero[-1][0] == "pd+" + sync
    assert [t for _, t in zero] == [t for _, t in plain]
    assert any(any(t) for _, t in plain)  # the run tracked: torques were not all zero


def test_runs_that_never_track_fail_the_comparison(capsys):
    argv = ["compare", "--tracker", "pd", "--duration", "0.01", "--json", "--no-progress"]
    assert cli.main([*argv, "--plant", "independent"]) == 1
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    for entry in result["strategies"].values():
        assert entry["stopped_runs"] == 1
        assert entry["rms_tracking_error_mm"] is None
    lines = captured.err.splitlines()
    assert len(lines) == 5  # parallel is the baseline's run: reported once
    assert all("without tracking" in line for line in lines)
