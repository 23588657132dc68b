"""`exohil check`: our own sessions pass, and each planted defect is found by its rule alone.

Every dump scenario and a short run, written in every format we write, must pass with zero
violations. The defects are planted in the `fault` dump (boot, set-up, operation, a drive
fault, quick stop, disable, reset, recovery), one per rule family the issue names, and each
must be found by exactly the rule that names it.
"""

import gzip
import json
import shutil
from pathlib import Path

import can
import pytest

from hostsim.canio import LOG_EPOCH_S, FrameLogger
from hostsim.check.engine import Checker, check_trace
from hostsim.check.trace import TraceError
from hostsim.cli import main as cli
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import DUMP_SCENARIOS, SCENARIOS
from protocol import cia402, ids

FORMATS = ("log", "asc", "blf", "trc", "csv", "mf4")


def _write_all(tmp_path, scenario, duration_s):
    """One run of `scenario`, logged at once in every format (as `run --log` and `dump`)."""
    runner = LockstepRunner(SCENARIOS[scenario](), RunConfig(duration_s=duration_s, seed=0))
    loggers = [FrameLogger(str(tmp_path / f"{scenario}.{fmt}")) for fmt in FORMATS]
    loggers.append(FrameLogger(str(tmp_path / f"{scenario}.log.gz")))
    for logger in loggers:
        runner.add_listener(logger)
    runner.run()
    for logger in loggers:
        logger.close()
    return [logger.path for logger in loggers]


@pytest.mark.parametrize("scenario", DUMP_SCENARIOS)
def test_every_dump_in_every_format_passes(tmp_path, scenario):
    duration = SCENARIOS[scenario]().default_duration_s
    for path in _write_all(tmp_path, scenario, duration):
        result = check_trace(path).as_dict()
        assert result["violations"] == [], path
        assert result["rules_checked"] >= 15, path  # far from an empty pass


def test_a_run_log_passes_and_the_cli_says_so(tmp_path, capsys):
    log = tmp_path / "run.blf"
    assert cli.main(["run", "--duration", "1.5", "--log", str(log), "--no-progress"]) == 0
    capsys.readouterr()
    report = tmp_path / "report.md"
    assert cli.main(["check", str(log), "--json", "--report", str(report)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["violations"] == [] and out["rules_checked"] >= 19
    assert out["sync"]["median_us"] == 2000
    assert "No violation." in report.read_text()


# -- the planted defects -------------------------------------------------------------------
@pytest.fixture(scope="module")
def fault_frames(tmp_path_factory):
    """The fault dump as a list of [time_us, can.Message], time from the log epoch."""
    path = tmp_path_factory.mktemp("check") / "fault.log"
    assert cli.main(["dump", "-o", str(path), "--scenario", "fault"]) == 0
    return [[round((m.timestamp - LOG_EPOCH_S) * 1e6), m] for m in can.LogReader(str(path))]


def _msg(can_id, data):
    return can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False)


def _find(frames, can_id, after_us, pred=lambda m: True):
    for i, (t, m) in enumerate(frames):
        if t >= after_us and m.arbitration_id == can_id and pred(m):
            return i
    raise AssertionError(f"no frame 0x{can_id:03X} after {after_us} us")


def _statusword(m):
    return int.from_bytes(m.data[:2], "little")


def _wrong_dlc(frames):
    i = _find(frames, ids.rpdo1_id(3), 300000)
    frames[i][1] = _msg(ids.rpdo1_id(3), bytes(frames[i][1].data) + b"\x00")


def _late_tpdo1(frames):
    s = _find(frames, ids.SYNC, 300000)
    i = _find(frames, ids.tpdo1_id(3), frames[s][0])
    frames[i][0] = frames[s][0] + 1800  # beyond the 1500 us deadline, before the next SYNC


def _illegal_transition(frames):
    i = _find(frames, ids.tpdo1_id(1), 300000)
    data = bytearray(frames[i][1].data)
    data[0:2] = (0x1233).to_bytes(2, "little")  # SWITCHED ON, though nobody disabled operation
    frames[i][1] = _msg(ids.tpdo1_id(1), data)


def _missing_heartbeat(frames):
    del frames[_find(frames, ids.heartbeat_id(3), 500000)]


def _unrequested_sdo_answer(frames):
    i = _find(frames, ids.SYNC, 300000)
    answer = _msg(ids.sdo_tx_id(1), bytes.fromhex("4B41600037120000"))  # upload of 0x6041
    frames.insert(i + 1, [frames[i][0] + 1, answer])


def _wrong_error_register(frames):
    i = _find(frames, ids.emcy_id(2), 0, lambda m: m.data[0:2] == b"\x05\x73")
    data = bytearray(frames[i][1].data)
    data[2] = 0x03  # generic + current: the encoder fault's device-profile bit is missing
    frames[i][1] = _msg(ids.emcy_id(2), data)


def _slow_quick_stop(frames):
    qs = _find(frames, ids.rpdo1_id(1), 0, lambda m: m.data[0] == cia402.CONTROLWORD_QUICK_STOP)
    t_qs = frames[qs][0]
    for t, m in frames:
        if m.arbitration_id == ids.tpdo1_id(1) and t_qs < t < t_qs + 10000:
            data = bytearray(m.data)
            data[0:2] = (0x1237).to_bytes(2, "little")  # still OPERATION ENABLED for 10 ms
            m.data = data


def _sync_early(frames):
    i = _find(frames, ids.SYNC, 300000)
    frames[i][0] -= 300


def _missing_boot_up(frames):
    del frames[_find(frames, ids.heartbeat_id(3), 0, lambda m: m.data[0] == 0)]


def _missing_reset_emcy(frames):
    del frames[_find(frames, ids.emcy_id(2), 900000, lambda m: m.data[0:2] == b"\x00\x00")]


def _missing_tpdo2(frames):
    del frames[_find(frames, ids.tpdo2_id(4), 300000)]


def _setup_step_skipped(frames):
    request = _find(frames, ids.sdo_rx_id(3), 0, lambda m: m.data[1:3] == b"\x5a\x60")
    response = _find(frames, ids.sdo_tx_id(3), frames[request][0])
    del frames[response]
    del frames[request]


def _foreign_frame(frames):
    i = _find(frames, ids.SYNC, 300000)
    frames.insert(i + 1, [frames[i][0] + 1, _msg(0x123, b"\x01")])


def _position_beyond_stroke(frames):
    i = _find(frames, ids.tpdo1_id(4), 300000)
    data = bytearray(frames[i][1].data)
    data[2:6] = (2000000).to_bytes(4, "little")  # 244 mm past the retracted end: 409 mm
    frames[i][1] = _msg(ids.tpdo1_id(4), data)


DEFECTS = {
    "FRAME-DLC": _wrong_dlc,
    "PDO-TPDO1": _late_tpdo1,
    "402-TRANSITION": _illegal_transition,
    "HB-PERIOD": _missing_heartbeat,
    "SDO-PAIR": _unrequested_sdo_answer,
    "EMCY-REGISTER": _wrong_error_register,
    "402-QUICK-STOP": _slow_quick_stop,
    "SYNC-PERIOD": _sync_early,
    "NMT-BOOT": _missing_boot_up,
    "EMCY-RESET": _missing_reset_emcy,
    "PDO-TPDO2": _missing_tpdo2,
    "CTRL-SETUP": _setup_step_skipped,
    "FRAME-ID": _foreign_frame,
    "FRAME-VALUE": _position_beyond_stroke,
}


def _check(frames):
    checker = Checker()
    frames = sorted(frames, key=lambda f: f[0])
    for t, m in frames:
        checker.feed(t, m)
    checker.finish(frames[-1][0])
    return checker.findings


def test_the_unaltered_dump_passes(fault_frames):
    assert _check(fault_frames).total == 0


@pytest.mark.parametrize("rule", sorted(DEFECTS))
def test_a_planted_defect_is_found_by_its_rule_alone(fault_frames, rule):
    frames = [[t, can.Message(**_fields(m))] for t, m in fault_frames]
    DEFECTS[rule](frames)
    findings = _check(frames)
    found = {r: n for r, n in findings.counts.items() if n}
    assert set(found) == {rule}, found
    assert all(v.rule == rule for v in findings.kept)


def _fields(m):
    return {
        "timestamp": m.timestamp,
        "arbitration_id": m.arbitration_id,
        "data": bytes(m.data),
        "is_extended_id": m.is_extended_id,
    }


@pytest.mark.parametrize("fmt", ("log", "asc", "blf", "trc", "csv"))
def test_a_truncated_file_is_found_by_trace_whole_alone(tmp_path, fmt):
    (path,) = [p for p in _write_all(tmp_path, "boot", 0.15) if p.endswith("." + fmt)]
    data = Path(path).read_bytes()
    cut = tmp_path / ("cut." + fmt)
    cut.write_bytes(data[: len(data) * 2 // 3 + 5])  # mid-record
    result = check_trace(str(cut))
    found = {r: n for r, n in result.findings.counts.items() if n}
    assert found == {"TRACE-WHOLE": 1}
    assert 0 < result.frames < check_trace(path).frames


def test_a_trace_that_cannot_be_read_is_exit_status_2(tmp_path, capsys):
    junk = tmp_path / "junk.log"
    junk.write_text("this is not a candump log\n")
    assert cli.main(["check", str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("exohil: error: cannot read") and err.count("\n") == 1
    with pytest.raises(TraceError):
        check_trace(str(tmp_path / "missing.asc"))
    assert cli.main(["check", str(tmp_path / "x.txt")]) == 2
    assert cli.main(["check", str(junk), "--nodes", "0-2"]) == 2


def test_violations_give_exit_status_1_and_a_report(tmp_path, fault_frames, capsys):
    path = tmp_path / "defect.log"
    frames = [[t, can.Message(**_fields(m))] for t, m in fault_frames]
    _wrong_error_register(frames)
    with can.CanutilsLogWriter(str(path)) as writer:
        for t, m in frames:
            m.timestamp = LOG_EPOCH_S + t / 1e6
            m.channel = "exohil0"
            writer.on_message_received(m)
    report = tmp_path / "r.md"
    assert cli.main(["check", str(path), "--report", str(report)]) == 1
    captured = capsys.readouterr()
    assert "EMCY-REGISTER" in captured.out and "VIOLATED" in captured.out
    assert captured.err.startswith("exohil: check failed: 1 violations")
    text = report.read_text()
    assert "| `EMCY-REGISTER` |" in text and "0x082" in text


def test_nodes_limits_the_check_to_those_drives(tmp_path, fault_frames):
    frames = [[t, can.Message(**_fields(m))] for t, m in fault_frames]
    _wrong_error_register(frames)  # drive 2
    checker = Checker(node_ids=(1, 3))
    for t, m in frames:
        checker.feed(t, m)
    checker.finish(frames[-1][0])
    assert checker.findings.total == 0 and checker.skipped > 1000


def test_a_gzipped_text_trace_reads_as_the_plain_one(tmp_path):
    (path,) = [p for p in _write_all(tmp_path, "boot", 0.1) if p.endswith(".trc")]
    packed = tmp_path / "boot.trc.gz"
    with open(path, "rb") as src, gzip.open(packed, "wb") as dst:
        shutil.copyfileobj(src, dst)
    assert check_trace(str(packed)).frames == check_trace(path).frames
