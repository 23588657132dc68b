"""`exohil campaign`: case generation, file checks, executors, results, resume, failures.

Cases are short (0.5 s simulated on rod-exercise) so that the runs stay a few seconds; the
Dask test starts a LocalCluster on 127.0.0.1 without dashboard.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from hostsim.campaign import results, spec
from hostsim.campaign.case import is_machine_column
from hostsim.cli import main as cli

SMALL = """
[campaign]
seed = 7
base = "--scenario rod-exercise --duration 0.5"
group_by = ["fault"]

[sample]
t = { uniform = [0.25, 0.35], decimals = 3 }
rod = { integers = [1, 4] }

[axes]
seed = [0, 1]
fault = { none = [], drop = "drop:0x18{rod}@{t}s+100ms" }
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def campaign_rows(path):
    return results.read_rows(path)


def comparable(rows, as_text=False):
    """Rows without the machine's columns; as_text: values as a CSV holds them."""

    def value(v):
        return ("" if v is None else str(v)) if as_text else v

    return [{k: value(v) for k, v in r.items() if not is_machine_column(k)} for r in rows]


# -- the file and its cases --------------------------------------------------------------


def test_cases_are_the_grid_with_seeded_samples_and_stable_ids(tmp_path):
    c = spec.load(write(tmp_path, SMALL))
    cases = c.cases()
    assert [(x.axes["seed"], x.axes["fault"]) for x in cases] == [
        ("0", "none"),
        ("0", "drop"),
        ("1", "none"),
        ("1", "drop"),
    ]
    again = spec.load(write(tmp_path, SMALL, "again.toml")).cases()
    assert [x.case_id for x in again] == [x.case_id for x in cases]
    assert [x.samples for x in again] == [x.samples for x in cases]
    drop = cases[1]
    t, rod = drop.samples["t"], drop.samples["rod"]
    assert 0.25 <= t <= 0.35 and 1 <= rod <= 4
    assert drop.args == (
        "--scenario",
        "rod-exercise",
        "--duration",
        "0.5",
        "--seed",
        "0",
        "--fault",
        f"drop:0x18{rod}@{spec.text(t)}s+100ms",
    )
    assert drop.command() == "exohil run " + " ".join(drop.args)
    # another seed value: the cases there were keep their samples and ids
    wider = spec.load(write(tmp_path, SMALL.replace("seed = [0, 1]", "seed = [0, 1, 2]"), "w.toml"))
    kept = {x.case_id: x.samples for x in wider.cases()}
    assert all(kept[x.case_id] == x.samples for x in cases) and len(kept) == 6
    # another campaign seed: other samples
    other = spec.load(write(tmp_path, SMALL.replace("seed = 7", "seed = 8"), "o.toml")).cases()
    assert other[1].samples != drop.samples


def test_placeholders_take_offsets_and_exclusions_drop_cases(tmp_path):
    text = """
[campaign]
base = "--duration {t+1.2}"
exclude = [{ setting = "independent", fault = "trunk" }]
[sample]
t = { integers = [1, 1] }
[axes]
setting = { coupled = "--plant coupled", independent = "--plant independent" }
fault = { rod = "push:1@{t}s+100ms:100N", trunk = "push-trunk:y@{t}s+100ms:10Nm" }
"""
    cases = spec.load(write(tmp_path, text)).cases()
    assert [(x.axes["setting"], x.axes["fault"]) for x in cases] == [
        ("coupled", "rod"),
        ("coupled", "trunk"),
        ("independent", "rod"),
    ]
    assert cases[0].args[:2] == ("--duration", "2.2")


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[axes]\nseed = [0, -1]\n", "seed must be non-negative"),
        ("[axes]\nmuscle-share = [0.5, 1.5]\n", "muscle share must be 0..1"),
        ("[axes]\nfault = ['drop@3s']\n", "drop needs a target"),
        ("[axes]\nstrategy = ['--no-such-option 1']\n", "unrecognized arguments"),
        ("[axes]\nstrategy = [3]\n", "values must be option strings"),
        ("[campaign]\nbase = '--log x.log'\n", "--log has no place in a campaign"),
        ("[campaign]\nbase = '--realtime'\n", "--realtime has no place in a campaign"),
        ("[campaign]\nbase = '--mirror'\n", "--mirror has no place in a campaign"),
        ("[campaign]\nbase = '--bus-timeout 2'\n", "--bus-timeout has no place in a campaign"),
        ("[campaign]\nbase = '--plant independent --muscle-share 0.3'\n", "apply to --plant"),
        ("[axes]\nfault = ['drop:1@{t}s']\n", "placeholder {t} names no value"),
        ("[campaign]\nsede = 1\n", "unknown key(s) sede"),
        ("[campaign]\ngroup_by = ['x']\n", "group_by must list axes"),
        ("[sample]\nt = { uniform = [2, 1] }\n", "lo <= hi"),
        ("[axes\n", "not valid TOML"),
    ],
)
def test_a_bad_file_is_one_line_and_status_2(tmp_path, capsys, text, fragment):
    path = write(tmp_path, text)
    out = tmp_path / "r.csv"
    assert cli.main(["campaign", path, "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("exohil: error: ") and fragment in err, err
    assert not out.exists()  # nothing ran


def test_bad_arguments_are_one_line(tmp_path, capsys):
    path = write(tmp_path, SMALL)
    assert cli.main(["campaign", path, "--scheduler", "http://x"]) == 2
    assert "scheduler must be local-dask or tcp://HOST:PORT" in capsys.readouterr().err
    assert cli.main(["campaign", path, "-o", str(tmp_path / "r.txt")]) == 2
    assert "results must be .parquet, .pq or .csv" in capsys.readouterr().err
    out = tmp_path / "r.csv"
    out.write_text("case_id\n")
    assert cli.main(["campaign", path, "-o", str(out)]) == 2
    assert "exists: --resume continues it" in capsys.readouterr().err


# -- running -----------------------------------------------------------------------------


def run_campaign(capsys, *argv):
    status = cli.main(["campaign", *argv, "--no-progress", "--json"])
    captured = capsys.readouterr()
    run_campaign.stderr = captured.err
    return status, json.loads(captured.out)


@pytest.mark.timeout(240)
def test_rows_are_identical_across_executors_and_worker_counts(tmp_path, capsys):
    path = write(tmp_path, SMALL)
    tables = {}
    for name, extra in [
        ("one.parquet", ["--workers", "1"]),
        ("two.parquet", ["--workers", "2"]),
        ("dask.csv", ["--scheduler", "local-dask", "--workers", "2"]),
    ]:
        out = str(tmp_path / name)
        status, summary = run_campaign(capsys, path, "-o", out, *extra)
        assert status == 0, summary
        assert summary["cases"] == 4 and summary["failed"] == 0 and summary["results"] == out
        tables[name] = campaign_rows(out)
    one = tables["one.parquet"]
    assert [r["case_index"] for r in one] == [0, 1, 2, 3]
    assert all(r["status"] == "ok" for r in one)
    assert {r["group"] for r in one} == {"fault=none", "fault=drop"}
    drops = [r for r in one if r["axis.fault"] == "drop"]
    assert all(r["injected.0.detected"] and r["detect_ms_max"] > 0 for r in drops)
    # each row is the run's summary: the case replayed alone gives the same figures
    replay = drops[0]["command"].split()[2:]
    assert cli.main(["run", *replay, "--json", "--no-progress"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert alone["injected"][0]["t_detect_s"] == drops[0]["injected.0.t_detect_s"]
    assert alone["rods"][1]["max_error_mm"] == drops[0]["rods.2.max_error_mm"]
    assert comparable(tables["two.parquet"]) == comparable(one)
    assert comparable(tables["dask.csv"], True) == comparable(one, True)


@pytest.mark.timeout(120)
def test_a_failing_case_is_a_row_and_the_campaign_goes_on(tmp_path, capsys):
    text = """
[campaign]
base = "--scenario rod-exercise --duration 0.5"
[axes]
plant = ["coupled", "independent"]
fault = { trunk = "push-trunk:y@0.3s+100ms:10Nm" }
"""
    out = str(tmp_path / "r.csv")
    status, summary = run_campaign(capsys, write(tmp_path, text), "-o", out, "--workers", "1")
    assert status == 1
    assert "1 cases errored or timed out" in run_campaign.stderr
    rows = campaign_rows(out)
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "push-trunk needs a plant with a trunk" in rows[1]["error"]
    assert summary["failed"] == 1
    worst = next(g for g in summary["groups"] if g["group"] == "plant=independent fault=trunk")
    assert worst["worst"]["status"] == "error"
    assert worst["worst"]["replay"].startswith("exohil run --scenario rod-exercise")


@pytest.mark.timeout(120)
def test_a_case_over_its_timeout_is_recorded(tmp_path, capsys):
    text = """
[campaign]
base = "--scenario rod-exercise --duration 5"
timeout_s = 0.05
"""
    out = str(tmp_path / "r.csv")
    status, summary = run_campaign(capsys, write(tmp_path, text), "-o", out, "--workers", "1")
    assert status == 1
    (row,) = campaign_rows(out)
    assert row["status"] == "timeout" and "timed out after 0.05 s" in row["error"]
    assert row["sim_time_s"] < 5


@pytest.mark.timeout(180)
def test_resume_runs_only_the_missing_cases(tmp_path, capsys):
    path = write(tmp_path, SMALL)
    out = str(tmp_path / "r.parquet")
    status, summary = run_campaign(capsys, path, "-o", out, "--workers", "1", "--limit", "2")
    assert status == 0 and summary["cases"] == 2
    first = campaign_rows(out)
    assert [r["case_index"] for r in first] == [0, 1]
    status, summary = run_campaign(capsys, path, "-o", out, "--workers", "1", "--resume")
    assert status == 0 and summary["cases"] == summary["done"] == 4
    rows = campaign_rows(out)
    assert [r["case_index"] for r in rows] == [0, 1, 2, 3]
    assert rows[:2] == first  # kept as they were (machine columns too): not run again
    assert rows[2]["worker.pid"] != first[0]["worker.pid"]


def test_parts_of_a_killed_parquet_writer_are_read_back(tmp_path):
    out = str(tmp_path / "r.parquet")
    table = results.open_table(out, resume=False)
    table.append([{"case_id": "a", "case_index": 0, "x": None}])
    table.append([{"case_id": "b", "case_index": 1, "x": 2.5, "y": "new"}])
    # no close(): as after SIGKILL; the parts alone hold the rows
    assert not os.path.exists(out)
    assert [r["case_id"] for r in results.read_rows(out)] == ["a", "b"]
    again = results.open_table(out, resume=True)
    again.append([{"case_id": "c", "case_index": 2, "x": 1.0}])
    again.close()
    rows = results.read_rows(out)
    assert [(r["case_id"], r["x"], r["y"]) for r in rows] == [
        ("a", None, None),
        ("b", 2.5, "new"),
        ("c", 1.0, None),
    ]
    assert not os.path.exists(out + ".parts")


@pytest.mark.timeout(180)
def test_ctrl_c_keeps_the_finished_rows(tmp_path):
    text = SMALL.replace("seed = [0, 1]", "seed = { range = [0, 12] }")
    path = write(tmp_path, text)
    out = str(tmp_path / "r.parquet")
    argv = [sys.executable, "-m", "hostsim.cli", "campaign", path, "-o", out, "--workers", "1"]
    proc = subprocess.Popen(
        argv + ["--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 150
        while not (os.path.isdir(out + ".parts") and os.listdir(out + ".parts")):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume runs them" in stderr
    kept = campaign_rows(out)
    assert 1 <= len(kept) < 24 and not os.path.exists(out + ".parts")
    assert f"({len(kept)} of 24 cases)" in stdout


@pytest.mark.timeout(180)
def test_a_running_scheduler_by_its_tcp_address(tmp_path, capsys):
    import logging

    from distributed import LocalCluster

    text = SMALL.replace("seed = [0, 1]", "seed = [0]").replace("none = [], ", "")
    path = write(tmp_path, text)
    local = str(tmp_path / "local.parquet")
    assert run_campaign(capsys, path, "-o", local, "--workers", "1")[0] == 0
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        out = str(tmp_path / "tcp.parquet")
        status, summary = run_campaign(capsys, path, "-o", out, "--scheduler", address)
    assert status == 0 and summary["done"] == 1
    assert comparable(campaign_rows(out)) == comparable(campaign_rows(local))


def test_the_summary_ranks_errors_then_failed_checks_then_undetected_then_the_figure():
    from hostsim.campaign.summary import summarise

    def row(i, group, status="ok", undetected=0, detect=None, err=None, **extra):
        return {
            "case_id": f"c{i}",
            "case_index": i,
            "group": group,
            "status": status,
            "undetected": undetected,
            "detect_ms_max": detect,
            "tracking_error_mm_max": err,
            "command": f"exohil run --seed {i}",
            **extra,
        }

    rows = [
        row(0, "a", detect=5.0, **{"injected.0.spec": "x"}),
        row(1, "a", detect=9.0, **{"injected.0.spec": "x"}),
        row(2, "a", undetected=1, detect=None, **{"injected.0.spec": "x"}),
        row(3, "b", err=0.5, **{"platform.posture_error_deg.max": 2.0, "x.max_sync_error_mm": 1}),
        row(4, "b", err=0.2, status="run-failed"),
        row(5, "c", err=0.1),
        row(6, "c", status="error"),
    ]
    groups = {g["group"]: g for g in summarise(rows)}
    assert groups["a"]["worst"]["case_id"] == "c2"  # undetected beats a slower detection
    assert groups["a"]["figures"]["detect_ms_max"]["max"] == 9.0
    assert groups["a"]["figures"]["detect_ms_max"]["median"] == 7.0
    assert groups["b"]["worst"]["case_id"] == "c4" and groups["b"]["run_failed"] == 1
    assert groups["b"]["figures"]["platform.posture_error_deg.max"]["max"] == 2.0
    assert groups["b"]["figures"]["x.max_sync_error_mm"]["max"] == 1
    assert groups["c"]["worst"]["case_id"] == "c6" and groups["c"]["failed"] == 1
    assert groups["c"]["worst"]["replay"] == "exohil run --seed 6 --log c6.log"
    del rows[2], rows[3]
    groups = {g["group"]: g for g in summarise(rows)}
    assert groups["a"]["worst"]["case_id"] == "c1"  # then the slowest detection
    assert groups["b"]["worst"]["case_id"] == "c3"
