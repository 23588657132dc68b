"""The `exohil` command line as a new user meets it: every help page, honest exit statuses,
hostile numbers, `exohil scenarios`, a plain install without the test extra, and which heavy
modules each command imports."""

import argparse
import json
import os
import subprocess
import sys

import pytest

from hostsim.cli import main as cli
from hostsim.cli import verdict
from hostsim.scenario import SCENARIOS

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _subcommand_paths(parser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*prefix, name)
                yield from _subcommand_paths(sub, (*prefix, name))


COMMANDS = sorted(_subcommand_paths(cli.build_parser()))


@pytest.mark.parametrize("flag", ["--help", "-h"])
@pytest.mark.parametrize("command", [(), *COMMANDS], ids=lambda c: " ".join(c) or "exohil")
def test_every_help_page_prints(command, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([*command, flag])
    assert exc.value.code == 0
    assert "usage: exohil" in capsys.readouterr().out


def _subparser(path):
    parser = cli.build_parser()
    for name in path:
        parser = next(
            a for a in parser._actions if isinstance(a, argparse._SubParsersAction)
        ).choices[name]
    return parser


@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_every_option_has_a_help_text(command):
    for action in _subparser(command)._actions:
        assert action.help, f"{' '.join(command)} {action.option_strings or action.dest}: no help"


def test_run_help_gives_the_exit_statuses(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    out = capsys.readouterr().out
    assert "exit status" in out and "130" in out and "never tracked" in out


# --- exit status of runs ---------------------------------------------------------------------


def _run(argv, capsys):
    rc = cli.main(["run", "--json", "--no-progress", *argv])
    captured = capsys.readouterr()
    return rc, json.loads(captured.out), captured.err.splitlines()


def test_a_run_whose_set_up_fails_exits_1_and_says_why(capsys):
    rc, result, err = _run(["--bitrate", "10000", "--duration", "0.5"], capsys)
    assert result["controller_phase"] == "FAILED"  # the JSON is printed anyway
    assert rc == verdict.EXIT_RUN_FAILED
    assert len(err) == 2 and all(line.startswith("exohil: run failed: ") for line in err)
    assert "never tracked" in err[0] and "ended FAILED" in err[1] and "SDO set-up" in err[1]


def test_a_run_that_never_reaches_run_exits_1(capsys):
    # at 125 kbit/s the drives' SDO set-up (0x1018 checks, 0x1006 and 0x1019 included)
    # outlasts the controller's SDO timeout for a drive served late
    rc, result, err = _run(["--bitrate", "125000", "--duration", "1"], capsys)
    assert result["controller_phase"] == "FAILED"
    assert rc == verdict.EXIT_RUN_FAILED
    assert err[0] == (
        "exohil: run failed: the controller never tracked (no cycle in phase RUN; it ended "
        "in FAILED); SDO set-up of drive 3 failed at 0x1000:0 (abort 0x05040000)"
    )


def test_a_good_run_and_a_fault_the_scenario_asks_for_exit_0(capsys):
    rc, result, err = _run(["--scenario", "boot"], capsys)
    assert (rc, err, result["controller_phase"]) == (0, [], "RUN")
    # the fault scenario stops all rods at 0.6 s on purpose: ending STOPPED is what it asks
    rc, result, err = _run(["--scenario", "fault", "--duration", "0.8"], capsys)
    assert (rc, err, result["controller_phase"]) == (0, [], "STOPPED")


@pytest.fixture(scope="module")
def good_result():
    from hostsim.runner import LockstepRunner, RunConfig

    scenario = SCENARIOS["boot"]()
    return LockstepRunner(scenario, RunConfig(duration_s=0.1)).run().as_dict()


def test_verdict_stopped_counts_only_where_the_scenario_injects_no_fault(good_result):
    stopped = dict(good_result, controller_phase="STOPPED")
    assert verdict.problems(good_result, SCENARIOS["lumbar"]()) == []
    assert verdict.problems(stopped, SCENARIOS["fault"]()) == []
    (line,) = verdict.problems(stopped, SCENARIOS["lumbar"]())
    assert line == "the controller ended STOPPED, which scenario lumbar does not ask for"


def test_verdict_a_rod_outside_its_stroke(good_result):
    rods = [dict(r) for r in good_result["rods"]]
    rods[2]["max_length_mm"] = 335.2
    rods[3]["min_length_mm"] = 164.95  # 0.05 mm into the end-stop spring: a rod at its stop
    (line,) = verdict.problems(dict(good_result, rods=rods), SCENARIOS["boot"]())
    assert line.startswith("rod 3 left its physical range 165..335 mm")


# --- hostile numbers: one line and exit 2, or a run that ends with a verdict -----------------

HOSTILE = ["1e-320", "1e308", "nan", "-inf", "-0"]
NUMERIC = [
    ["budget", "--rate", "{}"],
    ["budget", "--limit", "{}"],
    ["budget", "--bitrate", "{}"],
    ["budget", "--fd", "--data-bitrate", "{}"],
    ["ik", "{}", "0", "0"],
    ["fk", "{}", "250", "250", "250"],
    ["fk", "250", "250", "250", "250", "--guess", "0", "{}", "0"],
    ["fk", "250", "250", "250", "250", "--max-iter", "{}"],
    ["run", "--duration", "{}", "--scenario", "boot"],
    ["run", "--seed", "{}", "--scenario", "boot", "--duration", "0.01"],
    ["run", "--bitrate", "{}", "--scenario", "boot", "--duration", "0.01"],
    ["run", "--muscle-share", "{}", "--scenario", "boot", "--duration", "0.01"],
    ["run", "--strap-stiffness", "{}", "--scenario", "boot", "--duration", "0.01"],
    ["dump", "--seed", "{}", "--scenario", "boot", "--duration", "0.01", "-o", "{out}"],
    ["dump", "--duration", "{}", "--scenario", "boot", "-o", "{out}"],
]


@pytest.mark.parametrize("value", HOSTILE)
@pytest.mark.parametrize("template", NUMERIC, ids=lambda t: " ".join(t[:2]))
def test_hostile_numbers_get_one_line(template, value, tmp_path, capsys):
    argv = [a.format(value, out=tmp_path / "x.log") for a in template]
    if argv[0] == "run":
        argv += ["--json", "--no-progress"]
    rc = cli.main(argv)  # a traceback fails the test
    err = capsys.readouterr().err.splitlines()
    assert rc in (0, 1, 2)
    if rc == 2:
        assert len(err) == 1 and err[0].startswith("exohil: error: ")
    if value in ("nan", "-inf"):
        assert rc == 2


# --- exohil scenarios ------------------------------------------------------------------------


def test_scenarios_lists_every_built_in_scenario(capsys):
    assert cli.main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines if not line.startswith(" ")]
    assert names == list(SCENARIOS)
    assert lines[0].startswith("lumbar (default)")
    assert cli.main(["scenarios", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(SCENARIOS)
    by_name = {r["name"]: r for r in rows}
    assert by_name["fault"]["injects_fault"] and not by_name["lumbar"]["injects_fault"]
    assert by_name["lumbar"]["description"] == SCENARIOS["lumbar"]().description


# --- a plain install, and what each command imports -------------------------------------------

# a meta-path finder that refuses the test extra's packages, as on `pip install .` without it
_BLOCK = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("cantools", "canopen"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, _Block())
from hostsim.cli.main import main
"""


def _python(code, *argv):
    return subprocess.run(
        [sys.executable, "-c", code, *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["scenarios"], ["ik", "0", "0", "0"], ["budget"], ["protocol", "eds"]],
)
def test_commands_work_without_cantools_and_canopen(argv):
    proc = _python(_BLOCK + "sys.exit(main(sys.argv[1:]))", *argv)
    assert proc.returncode == 0, proc.stderr


def test_protocol_dbc_without_cantools_is_one_line_with_a_hint():
    proc = _python(_BLOCK + "sys.exit(main(sys.argv[1:]))", "protocol", "dbc")
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "exohil: error: the DBC generator needs cantools, a dependency of exohil: "
        "pip install cantools"
    ]


_IMPORTED = """
import sys
from hostsim.cli.main import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
heavy = ("scipy", "cantools", "can", "matplotlib")
print(" ".join(m for m in heavy if m in sys.modules))
"""


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["run", "--help"], ["ik", "0", "0", "0"], ["budget"], ["scenarios"]],
)
def test_light_commands_do_not_import_scipy_cantools_or_python_can(argv):
    proc = _python(_IMPORTED, *argv)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == ""
