"""`exohil run --fault` and `exohil faults`: the JSON `injected` list, the table, one-line
errors with status 2, and the exit status of a run whose fault stops the controller."""

import json

import pytest

from hostsim.cli import main as cli
from hostsim.faults import KINDS

INJECTED_KEYS = {
    "spec",
    "t_inject_s",
    "detected",
    "t_detect_s",
    "detected_by",
    "code",
    "stop_category",
    "t_safe_s",
    "max_overtravel_mm",
    "max_force_N",
}


def test_run_with_faults_reports_each_injected_fault(capsys):
    argv = ["run", "--scenario", "rod-exercise", "--duration", "0.33", "--json"]
    argv += ["--fault", "drop:0x182@300ms+20ms", "--fault", "push:3@0.31s+5ms:20N"]
    status = cli.main(argv)
    out = json.loads(capsys.readouterr().out)
    assert status == 0  # STOPPED is the reaction a fault asks for
    assert out["controller_phase"] == "STOPPED"
    assert [item["spec"] for item in out["injected"]] == [
        "drop:0x182@300ms+20ms",
        "push:3@310ms+5ms:20N",
    ]
    assert all(set(item) == INJECTED_KEYS for item in out["injected"])
    drop = out["injected"][0]
    assert drop["detected"] and drop["code"] == 0xFF06
    assert {"time_s", "source", "code", "text"} == set(out["faults"][0])  # kept as it was


def test_run_without_faults_has_an_empty_injected_list(capsys):
    assert cli.main(["run", "--duration", "0.1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["injected"] == []


def test_the_summary_table_shows_the_injected_faults(capsys):
    argv = ["run", "--scenario", "rod-exercise", "--duration", "0.32", "--no-progress"]
    assert cli.main([*argv, "--fault", "sync-loss@300ms"]) == 0
    text = capsys.readouterr().out
    assert "injected faults:" in text and "sync-loss@300ms" in text
    assert "sync-loss@300ms: detected by drive" in text


@pytest.mark.parametrize(
    "spec, fragment",
    [
        ("drop@3s", "drop needs a target"),
        ("push:2@3s", "push needs a value"),
        ("bogus@1s", "unknown kind 'bogus'"),
        ("runaway:9@1s", "runaway target must be a drive"),
    ],
)
def test_a_malformed_fault_is_one_line_and_status_2(capsys, spec, fragment):
    assert cli.main(["run", "--fault", spec]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1
    assert err[0].startswith("exohil: error: argument --fault: fault spec %r" % spec)
    assert fragment in err[0]


def test_a_fault_the_plant_cannot_take_is_status_2(capsys):
    assert cli.main(["run", "--plant", "independent", "--fault", "push-trunk:y@1s:5Nm"]) == 2
    assert "needs a plant with a trunk" in capsys.readouterr().err


def test_faults_lists_every_kind_with_its_syntax(capsys):
    assert cli.main(["faults"]) == 0
    text = capsys.readouterr().out
    for kind in KINDS.values():
        assert kind.syntax() in text and kind.example in text
    assert cli.main(["faults", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["kind"] for row in rows] == list(KINDS)
    assert rows[0]["example"] == "drop:0x182@3s+300ms"
