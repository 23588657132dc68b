"""`exohil bench` and its registry (hostsim/bench/): every benchmark runs at tiny sizes and
gives its figures; cost accounting splits a run without changing it. No timing is asserted:
speed is measured by the benchmark, never by a test."""

import json

import pytest

from hostsim import bench
from hostsim.cli import main as cli
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import lumbar

FIGURE = {"median", "min", "max", "n"}
HEADLINE = {
    "realtime_factor",
    "overhead_ratio",
    "firmware_step_us_cpython",
    "bus_vs_python_can_virtual",
    "cost_growth",
    "startup_cpu_s",
}


@pytest.mark.timeout(240)
def test_every_benchmark_runs_at_tiny_sizes():
    failed = []
    doc = bench.run(bench.SIZES["tiny"], failed=failed)
    assert failed == []
    assert set(doc["benchmarks"]) == set(bench.load())
    assert set(doc["headline"]) >= HEADLINE
    for key in HEADLINE - {"cost_growth"}:
        assert set(doc["headline"][key]) == FIGURE, key
    split = doc["benchmarks"]["lockstep"]["split_us_per_cycle"]
    assert {"firmware", "drives", "plant", "bus", "listeners", "runner", "total"} <= set(split)
    fw = doc["benchmarks"]["firmware_step"]
    assert fw["cpython"]["cycles"] > 0
    assert set(fw["cpython"]["modules_us"]) >= {"reference", "tracker", "supervisor_check"}
    assert doc["benchmarks"]["callgrind"]["skipped"]  # minutes under valgrind: not tiny
    growth = doc["headline"]["cost_growth"]
    assert len(growth["runs"]) == len(bench.SIZES["tiny"].growth_s)
    assert growth["log_bytes"] > 0
    json.dumps(doc)  # the document is JSON as it stands


def test_a_failing_benchmark_is_reported_and_the_others_still_run(monkeypatch):
    registry = dict(bench.load())

    def broken(ctx):
        raise ValueError("no such figure")

    registry["broken"] = bench.Benchmark("broken", "fails", broken)
    monkeypatch.setattr(bench, "REGISTRY", registry)
    monkeypatch.setattr(bench, "load", lambda: registry)
    failed = []
    doc = bench.run(bench.SIZES["tiny"], only=["broken", "bus_virtual"], failed=failed)
    assert failed == [("broken", "ValueError: no such figure")]
    assert doc["benchmarks"]["broken"]["error"] == "ValueError: no such figure"
    assert "bus_vs_python_can_virtual" in doc["headline"]


def test_cli_bench_json_and_output_file(capsys, tmp_path):
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--quick", "--only", "bus_virtual", "--json", "-o", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    assert set(printed["headline"]["bus_vs_python_can_virtual"]) == FIGURE


@pytest.mark.parametrize(
    "argv",
    [["bench", "--only", "nosuch"], ["bench", "--baseline", "/nonexistent"]],
)
def test_cli_bench_bad_argument_is_one_line(capsys, argv):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("exohil: error:") and err.count("\n") == 1


def _frames(account_costs):
    runner = LockstepRunner(lumbar(), RunConfig(duration_s=0.4), account_costs=account_costs)
    frames = []
    runner.add_listener(lambda f, t, s: frames.append((t, s, f.can_id, bytes(f.data))))
    return runner.run(), frames


def test_cost_accounting_splits_the_run_without_changing_it():
    plain, plain_frames = _frames(False)
    split, split_frames = _frames(True)
    assert plain_frames == split_frames
    assert set(plain.cost_us_per_cycle) == {"total"}
    parts = {k: v for k, v in split.cost_us_per_cycle.items() if k != "total"}
    assert set(parts) == {"firmware", "drives", "plant", "bus", "listeners", "runner"}
    assert all(v > 0 for v in parts.values())
    assert sum(parts.values()) == pytest.approx(split.cost_us_per_cycle["total"])


def test_cost_clock_books_nested_time_to_the_inner_account(monkeypatch):
    from hostsim import runner as runner_mod

    clock = {"now": 0}
    monkeypatch.setattr(runner_mod.time, "perf_counter_ns", lambda: clock["now"])
    cost = {"drives": 0, "plant": 0}
    costs = runner_mod._CostClock(cost)

    def plant_advance():
        clock["now"] += 5

    inner = costs.wrap(plant_advance, "plant")

    def drive_step():
        clock["now"] += 3
        inner()
        clock["now"] += 2

    costs.wrap(drive_step, "drives")()
    assert cost == {"drives": 5, "plant": 5}


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "tracker, sync", [("pd", "parallel"), ("backstepping", "mean_deviation_coupling")]
)
def test_the_firmware_replay_rebuilds_any_tracker_configuration(tmp_path, tracker, sync):
    # the replay rebuilds the recorded tracker from its description: a synchronised
    # tracker nests its base tracker and strategy, which must come back as they were
    from hostsim.bench import firmware_step, python_exe

    events = tmp_path / "events.txt"
    assert firmware_step.record(events, 0.6, tracker=tracker, sync=sync) > 0
    header = json.loads(events.read_text().splitlines()[0])
    if sync != "parallel":
        assert header["tracker"]["class"] == "SynchronisedTrackerConfig"
        assert header["tracker"]["kwargs"]["tracker"]["class"] == "BacksteppingConfig"
    out = firmware_step.replay([python_exe()], events)
    assert out["cycles"] >= 0 and "modules_ns" in out
