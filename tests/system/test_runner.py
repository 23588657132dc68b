"""End to end in lockstep: determinism, cycle timing, tracking, and logs that tools read."""

import dataclasses
import errno
import importlib.util
import os
import shutil
import subprocess
from pathlib import Path

import can
import numpy as np
import pytest

from hostsim import recorder
from hostsim.canio import LOG_EPOCH_S, FrameLogger, LogWriteError
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import CLEAR_FAULT, INJECT_FAULT, OPERATOR_RESET, Event, rod_exercise
from protocol import busload, cia402, emcy, ids
from protocol.busload import frame_bits_to_eof


def _run_with_log(tmp_path, name, seed, duration_s=1.0):
    path = str(tmp_path / name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    runner = LockstepRunner(rod_exercise(), RunConfig(duration_s=duration_s, seed=seed))
    logger = FrameLogger(path)
    runner.add_listener(logger)
    result = runner.run()
    logger.close()
    return path, result


def test_same_seed_gives_byte_identical_logs(tmp_path):
    a, _ = _run_with_log(tmp_path, "a.log", seed=7)
    b, _ = _run_with_log(tmp_path, "b.log", seed=7)
    c, _ = _run_with_log(tmp_path, "c.log", seed=8)
    data_a, data_b, data_c = (Path(p).read_bytes() for p in (a, b, c))
    assert data_a == data_b
    assert len(data_a) > 100_000
    assert data_a != data_c  # the seed matters (timing jitter, load-cell noise)


def test_sync_exactly_every_cycle_in_lockstep(captured_run):
    _, frames, result = captured_run(rod_exercise(), RunConfig(duration_s=1.0))
    syncs = np.array([t for t, f in frames if f.can_id == ids.SYNC])
    assert len(syncs) > 400
    # sent on the 2000 us grid, delivered at the frame's end: the SYNC counter byte changes
    # its stuff bits from cycle to cycle (at most 10 at 1 Mbit/s, 1 us each)
    jitter = busload.frame_bits_worst_case(1) - busload.frame_bits_nominal(1)
    assert set(np.diff(syncs)) <= set(range(2000 - jitter, 2000 + jitter + 1))
    assert 2000 - jitter <= result.as_dict()["bus"]["sync_period_us_min"] <= 2000
    assert 2000 <= result.as_dict()["bus"]["sync_period_us_max"] <= 2000 + jitter


def test_tpdo1_arrives_after_its_sync_by_response_time_plus_frame_time(captured_run):
    response_us = 100
    config = RunConfig(duration_s=0.3, drive_response_us=(response_us, response_us))
    _, frames, _ = captured_run(rod_exercise(), config)
    checked = 0
    for i, (t, f) in enumerate(frames):
        if f.can_id != ids.SYNC:
            continue
        later = [(t2, f2) for t2, f2 in frames[i + 1 : i + 20] if f2.can_id == ids.tpdo1_id(1)]
        if not later:
            continue
        t2, f2 = later[0]
        # drive 1 has the lowest TPDO1 id of the four that queue together: it goes first
        assert t2 - t == response_us + frame_bits_to_eof(f2.can_id, f2.data)
        checked += 1
    assert checked > 100


def test_rod_exercise_tracks_within_thresholds_on_independent_rods(captured_run):
    _, _, result = captured_run(
        rod_exercise(), RunConfig(duration_s=6.0, seed=3, plant="independent")
    )
    out = result.as_dict()
    assert out["controller_phase"] == "RUN"
    assert out["faults"] == []
    for rod in out["rods"]:
        assert rod["rms_error_mm"] < 0.1
        assert rod["max_error_mm"] < 0.5
        assert 160.0 < rod["min_length_mm"] < rod["max_length_mm"] < 340.0
        assert rod["peak_torque_mNm"] < 282.0  # the drive's current limit, 3 x 1.74 A x Km
    # the moves really happen: flexion takes rods 1 and 4 down by 25 mm
    assert out["rods"][0]["min_length_mm"] == pytest.approx(271.57 - 25, abs=0.5)


def test_measured_bus_load_matches_the_frames_it_carried(captured_run):
    runner, frames, result = captured_run(rod_exercise(), RunConfig(duration_s=1.0))
    out = result.as_dict()["bus"]
    assert out["frames"] == len(frames)
    # 4 RPDO1 + 4 TPDO1 + SYNC each cycle, TPDO2 every 10th: about 45 % of 1 Mbit/s
    assert 40.0 < out["load_pct"] < 52.0


MF4 = pytest.param(
    ".mf4",
    marks=pytest.mark.skipif(importlib.util.find_spec("asammdf") is None, reason="no asammdf"),
)


@pytest.mark.parametrize(
    "suffix", [".log", ".asc", ".blf", ".trc", ".csv", MF4, ".log.gz", ".asc.gz"]
)
def test_same_seed_writes_the_same_bytes_in_every_format(tmp_path, suffix):
    # in two folders: a writer that embeds the path (python-can's .trc) or the wall clock
    # (.asc's date, .mf4's start time) differs between the two
    a, _ = _run_with_log(tmp_path, "first/run" + suffix, seed=3, duration_s=0.2)
    b, _ = _run_with_log(tmp_path, "second/run" + suffix, seed=3, duration_s=0.2)
    assert Path(a).read_bytes() == Path(b).read_bytes()


def test_asc_date_and_times_are_the_epoch_and_virtual_time(tmp_path):
    log, _ = _run_with_log(tmp_path, "run.log", seed=1, duration_s=0.2)
    asc, _ = _run_with_log(tmp_path, "run.asc", seed=1, duration_s=0.2)
    lines = Path(asc).read_text().splitlines()
    assert lines[0] == "date Thu Jan 01 00:00:00.000 2026"
    assert lines[3] == "Begin Triggerblock Thu Jan 01 00:00:00.000 2026"
    absolute = [m.timestamp for m in can.ASCReader(asc, relative_timestamp=False)]
    assert absolute[0] >= LOG_EPOCH_S
    assert absolute == pytest.approx([m.timestamp for m in can.LogReader(log)], abs=1e-6)


def _de_locale(tmp_path):
    """A compiled de_DE locale in tmp_path (asc2log parses a 24-hour date in de_DE), or None."""
    if shutil.which("localedef") is None:
        return None
    (tmp_path / "locale").mkdir()
    proc = subprocess.run(
        ["localedef", "-i", "de_DE", "-f", "UTF-8", str(tmp_path / "locale" / "de_DE")],
        capture_output=True,
        timeout=120,
    )
    return str(tmp_path / "locale") if proc.returncode in (0, 1) else None


@pytest.mark.skipif(shutil.which("asc2log") is None, reason="can-utils not installed")
def test_can_utils_asc2log_reads_our_asc_with_its_date(tmp_path):
    log, _ = _run_with_log(tmp_path, "run.log", seed=1, duration_s=0.2)
    asc, _ = _run_with_log(tmp_path, "run.asc", seed=1, duration_s=0.2)
    env = dict(os.environ)
    locale_dir = _de_locale(tmp_path)
    if locale_dir is not None:
        env["LOCPATH"] = locale_dir
    proc = subprocess.run(
        ["asc2log", "-I", asc], capture_output=True, text=True, timeout=60, env=env
    )
    assert proc.returncode == 0, proc.stderr
    ours = Path(log).read_text().splitlines()
    theirs = proc.stdout.splitlines()
    # asc2log names the channel can0; the frames are ours, one for one
    assert [line.split()[2:] for line in theirs] == [line.split()[2:] for line in ours]
    if locale_dir is None or "Setting locale" in proc.stderr:
        pytest.skip("no de_DE locale for asc2log's date parser; frames checked, date not")
    assert "Not able to determine" not in proc.stderr
    # asc2log (can-utils 2020.11) leaves tm_isdst uninitialised before mktime(): in about one
    # run in four every time comes out exactly one hour early. Our date is right when the
    # times agree exactly, or are all off by exactly that hour and nothing else.
    t_ours = [float(line.split()[0].strip("()")) for line in ours]
    t_theirs = [float(line.split()[0].strip("()")) for line in theirs]
    shift_s = round(t_ours[0] - t_theirs[0])
    assert shift_s in (0, 3600)
    assert [round(a - b - shift_s, 6) for a, b in zip(t_ours, t_theirs, strict=True)] == [
        0.0
    ] * len(t_ours)


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc", ".csv"])
def test_python_can_reads_every_log_format_back(tmp_path, suffix):
    path, result = _run_with_log(tmp_path, "run" + suffix, seed=1, duration_s=0.2)
    messages = list(can.LogReader(path))
    assert len(messages) == result.as_dict()["bus"]["frames"]
    ids_seen = {m.arbitration_id for m in messages}
    assert {ids.SYNC, ids.tpdo1_id(1), ids.rpdo1_id(4), ids.heartbeat_id(2)} <= ids_seen


def test_rpdo_loss_makes_the_drives_quick_stop_and_report(running_runner):
    runner = running_runner(rod_exercise(), RunConfig(duration_s=1.0))
    runner.run_until(600_000)
    assert runner.controller.tracking()
    # the control task hangs while SYNC keeps going: no RPDO1 reaches the drives
    runner.controller._control = lambda: []
    runner.run_until(700_000)
    out = runner.result(1.0).as_dict()
    codes = {(f["source"], f["code"]) for f in out["faults"]}
    assert {("node %d" % n, 0x8250) for n in ids.DRIVE_NODE_IDS} <= codes
    # the drives brake to standstill and hold there on their own (0x605A = 6)
    assert all(d.cia402_state == cia402.QUICK_STOP_ACTIVE for d in runner.drives)
    assert all(abs(runner.plant.motor_speed_rad_s(r)) < 2.0 for r in range(4))


class _FillingFile:
    """A text file that takes `room` characters, then writes part of the next write and
    fails as a full disk does."""

    def __init__(self, file, room):
        self.file = file
        self.room = room

    def write(self, text):
        if len(text) > self.room:
            self.file.write(text[: self.room])
            self.file.flush()
            self.room = 0
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= len(text)
        return self.file.write(text)

    def __getattr__(self, name):
        return getattr(self.file, name)


def test_a_full_disk_ends_the_run_and_leaves_a_log_of_whole_frames(tmp_path):
    path = tmp_path / "full.log"
    runner = LockstepRunner(rod_exercise(), RunConfig(duration_s=0.5, seed=1))
    logger = FrameLogger(str(path))
    logger._writer.file = _FillingFile(logger._writer.file, room=20_000 + 17)
    runner.add_listener(logger)
    with pytest.raises(LogWriteError) as failed:
        runner.run()
    logger.close()
    assert failed.value.errno == errno.ENOSPC and failed.value.filename == str(path)
    text = path.read_text()
    assert text.endswith("\n") and 19_900 < len(text) <= 20_017
    frames = list(can.LogReader(str(path)))
    assert len(frames) == len(text.splitlines()) == logger.frames


@pytest.mark.parametrize(
    ("kwargs", "says"),
    [
        ({"time_s": 1.0, "action": CLEAR_FAULT, "rod": 2}, "needs the EMCY code"),
        ({"time_s": 1.0, "action": INJECT_FAULT, "rod": 4, "code": 0x7305}, "rod must be 0..3"),
        ({"time_s": -0.1, "action": OPERATOR_RESET}, "time_s must be >= 0"),
        ({"time_s": float("nan"), "action": OPERATOR_RESET}, "finite"),
        ({"time_s": 1.0, "action": "reboot"}, "unknown"),
        ({"time_s": 1.0, "action": INJECT_FAULT, "code": 0x10000}, "EMCY code"),
        ({"time_s": 1.0, "action": OPERATOR_RESET, "rod": 1}, "no rod"),
    ],
)
def test_bad_scenario_events_are_refused_when_built(kwargs, says):
    with pytest.raises(ValueError, match=says):
        Event(**kwargs)


def test_a_scenario_cannot_clear_a_fault_it_never_injected():
    clear = Event(0.9, CLEAR_FAULT, rod=2, code=emcy.ENCODER_FAULT)
    with pytest.raises(ValueError, match="never injected"):
        dataclasses.replace(rod_exercise(), events=(clear,))
    inject = Event(0.5, INJECT_FAULT, rod=2, code=emcy.ENCODER_FAULT)
    scenario = dataclasses.replace(rod_exercise(), events=(clear, inject))  # order: by time
    assert len(scenario.events) == 2
    with pytest.raises(ValueError, match="four positive lengths"):
        dataclasses.replace(rod_exercise(), initial_lengths_m=(0.27,) * 3)


def test_the_recorder_starts_small_and_grows_with_the_run(monkeypatch):
    week_s = 7 * 24 * 3600
    runner = LockstepRunner(rod_exercise(), RunConfig(duration_s=week_s))
    assert len(runner.recorder.ref_um) <= 10_000  # not a week of cycles up front
    assert runner.recorder.nbytes() < 2_000_000
    reference = LockstepRunner(rod_exercise(), RunConfig(duration_s=0.3, seed=2)).run()
    monkeypatch.setattr(recorder, "INITIAL_CYCLES", 16)
    small = LockstepRunner(rod_exercise(), RunConfig(duration_s=0.3, seed=2))
    assert len(small.recorder.sync_us) == 20
    grown = small.run()
    assert len(small.recorder.sync_us) >= grown.cycles > 100  # grown three times
    assert grown.rods == reference.rods and grown.bus == reference.bus
