"""`exohil replay`: one side of a trace against our emulation of the other side.

Our own sessions replay without divergence either way (the emulation is deterministic and
the trace is put back on its virtual time); a trace whose recorded side did something ours
does not (a drive fault injected in the plant, a changed statusword, a lost SDO answer)
diverges exactly there.
"""

import json

import can
import pytest

from hostsim.canio import LOG_EPOCH_S
from hostsim.check.replay import replay
from hostsim.cli import main as cli
from protocol import ids


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "nominal.log"
    assert cli.main(["dump", "-o", str(path), "--scenario", "nominal", "--duration", "0.3"]) == 0
    return path


@pytest.mark.parametrize("side", ["drives", "controller"])
def test_our_own_session_replays_without_divergence(nominal, side):
    result = replay(str(nominal), side)
    assert result["divergences"] == []
    assert result["frames_replayed"] > 600
    assert len(result["streams"]) >= 9  # states, NMT, SDO, controlwords...


def test_a_drive_fault_of_the_recorded_drive_diverges_where_it_happened(tmp_path, capsys):
    path = tmp_path / "fault.asc"
    assert cli.main(["dump", "-o", str(path), "--scenario", "fault", "--duration", "0.7"]) == 0
    capsys.readouterr()
    assert cli.main(["replay", str(path), "--as", "drives", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    got = {(d["stream"], d["kind"], d["recorded"]) for d in out["divergences"]}
    # the encoder fault was injected into the recorded drive 2, not into ours
    assert got == {
        ("node 2 EMCY", "missing", "0x7305"),
        ("drive 2 CiA 402 state", "value", "FAULT"),
    }
    assert all(0.6 <= d["time_s"] < 0.61 for d in out["divergences"])


def _rewrite(src, dst, change):
    frames = [[round((m.timestamp - LOG_EPOCH_S) * 1e6), m] for m in can.LogReader(str(src))]
    change(frames)
    with can.CanutilsLogWriter(str(dst)) as writer:
        for _t, m in frames:
            writer.on_message_received(m)


def test_a_changed_statusword_and_a_lost_sdo_answer_diverge(nominal, tmp_path):
    def change(frames):
        i = next(
            i
            for i, (t, m) in enumerate(frames)
            if t > 200000 and m.arbitration_id == ids.tpdo1_id(3)
        )
        m = frames[i][1]
        m.data = bytearray(b"\x33\x12") + m.data[2:]  # SWITCHED ON for one cycle
        j = next(i for i, (t, m) in enumerate(frames) if m.arbitration_id == ids.sdo_tx_id(4))
        del frames[j]

    path = tmp_path / "changed.log"
    _rewrite(nominal, path, change)
    found = {(d["stream"], d["kind"]) for d in replay(str(path), "drives")["divergences"]}
    # the recorded drive 3 went to SWITCHED ON, ours stayed (nothing in its stream there);
    # from the lost answer on, the recorded drive 4's answers are one ahead of ours
    assert found == {("drive 3 CiA 402 state", "missing"), ("drive 4 SDO answers", "value")}


def test_exit_status_0_and_2(nominal, tmp_path, capsys):
    assert cli.main(["replay", str(nominal), "--as", "controller"]) == 0
    assert "0 diverge" in capsys.readouterr().out
    assert cli.main(["replay", str(tmp_path / "none.log"), "--as", "drives"]) == 2
    assert cli.main(["replay", str(nominal)]) == 2  # --as is required
