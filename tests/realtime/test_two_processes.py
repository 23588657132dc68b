"""Two processes over the hub: a real-time run, its ending on a signal, a killed controller.

Every test is bounded (pytest-timeout) and stops its processes itself. Under CPU load the
controller may overrun and stop, or its set-up may time out: the assertions are about what
holds whatever the timing (nothing lost, logs whole, drives left safe), never timing figures.
"""

import signal
import time

import can
import pytest
from rt_helpers import exohil, last_json, rt_priority_args

from hostsim import busopts
from hostsim.hub import SocketcandHub
from protocol import cia402, emcy, ids, pdo
from protocol.frame import Frame

# what a drive reports when its controller goes silent: RPDO deadline, SYNC or heartbeat loss
LOST_CONTROLLER = {emcy.RPDO_TIMEOUT, emcy.SYNC_ERROR, emcy.HEARTBEAT_ERROR}
SAFE_STATES = {"QUICK STOP ACTIVE", "SWITCH ON DISABLED", "FAULT", "FAULT REACTION ACTIVE"}


def read_log(path):
    with can.LogReader(str(path)) as reader:
        return list(reader)


@pytest.mark.timeout(240)
def test_a_realtime_run_over_a_private_hub_loses_nothing_and_logs_every_frame(tmp_path, children):
    log = tmp_path / "rt.log"
    proc = exohil(
        "run",
        "--realtime",
        "--duration",
        "1.5",
        "--json",
        "--log",
        str(log),
        "--sync-timeout-cycles",
        "50",
    )
    children.append(proc)
    out, err = proc.communicate(timeout=200)
    assert proc.returncode in (0, 1), err
    result = last_json(out)
    rt = result["realtime"]
    assert "(private hub)" in result["bus"] and "127.0.0.1" in result["bus"]
    assert result["problems"] == [], result["problems"]
    assert rt["frames_lost"]["total"] == 0
    c, d = rt["controller"]["stats"], rt["drives"]["stats"]
    assert c["send_errors"] == 0 and d["send_errors"] == 0
    # the listener joined before both sides: it heard every frame either sent
    frames = read_log(log)
    assert len(frames) == result["log"]["frames"] == c["frames_sent"] + d["frames_sent"]
    assert all(abs(m.timestamp - time.time()) < 3600 for m in frames)  # wall clock
    if proc.returncode == 0:  # it tracked: SYNC went out and every drive answered it
        assert result["controller"]["tracked_cycles"] > 0
        assert rt["sync_period_us"]["count"] > 0
        assert sorted(rt["sync_to_tpdo1_us"]) == ["1", "2", "3", "4"]
        assert all(drive["was_enabled"] for drive in result["drives"])
    else:
        assert "exohil: run failed:" in err


@pytest.mark.timeout(240)
def test_sigint_quick_stops_the_drives_closes_the_log_and_prints_the_summary(tmp_path, children):
    log = tmp_path / "rt.log"
    proc = exohil(
        "run",
        "--realtime",
        "--duration",
        "120",
        "--json",
        "--log",
        str(log),
        "--sync-timeout-cycles",
        "50",
    )
    children.append(proc)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not log.exists() or log.stat().st_size < 64_000):
        time.sleep(0.2)  # about a thousand frames: the system is up
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=100)
    assert proc.returncode == 130, err
    result = last_json(out)
    assert result["interrupted"] is True
    assert result["realtime"]["frames_lost"]["total"] == 0
    for drive in result["drives"]:
        assert drive["cia402_state"] in SAFE_STATES, drive
        assert drive["power_stage"] != "torque"
    assert len(read_log(log)) == result["log"]["frames"] > 0


def statuswords(bus, seen, timeout_s):
    """Collect each drive's last TPDO1 statusword for up to timeout_s."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = bus.recv(0.05)
        if msg is None:
            continue
        node = msg.arbitration_id - ids.TPDO1_BASE
        if node in ids.DRIVE_NODE_IDS:
            values = pdo.unpack_tpdo1(Frame(msg.arbitration_id, bytes(msg.data)))
            if values is not None:
                seen[node] = cia402.state_from_statusword(values[0])
        if len(seen) == 4 and all(s == cia402.OPERATION_ENABLED for s in seen.values()):
            return True
    return False


@pytest.mark.timeout(300)
def test_a_killed_controller_leaves_the_drives_to_time_out_into_a_safe_stop(children):
    with SocketcandHub(port=0) as hub:
        config = hub.bus_kwargs("exohil")
        bus_args = [
            "-i",
            "socketcand",
            "-c",
            "exohil",
            "--bus-kwargs",
            "host=127.0.0.1",
            "port=%d" % hub.port,
        ]
        bus_args += rt_priority_args()
        drives = exohil("node", "drives", "--json", "--sync-timeout-cycles", "25", *bus_args)
        children.append(drives)
        watcher = busopts.open_bus(config)
        try:
            enabled = False
            for _attempt in range(3):  # a set-up that timed out on a loaded host: again
                controller = exohil("node", "controller", *bus_args)
                children.append(controller)
                seen = {}
                enabled = statuswords(watcher, seen, 40.0)
                controller.kill()  # SIGKILL: nothing of it runs any more
                controller.communicate(timeout=30)
                if enabled:
                    break
            assert enabled, "the drives never reached OPERATION ENABLED"
            # the drives notice on their own (no RPDO, no SYNC) and say so by EMCY
            timed_out = set()
            end = time.monotonic() + 30
            while len(timed_out) < 4 and time.monotonic() < end:
                msg = watcher.recv(0.1)
                if msg is None:
                    continue
                node = msg.arbitration_id - ids.EMCY_BASE
                code = int.from_bytes(bytes(msg.data[:2]), "little") if len(msg.data) >= 2 else 0
                if node in ids.DRIVE_NODE_IDS and code in LOST_CONTROLLER:
                    timed_out.add(node)
            assert timed_out == set(ids.DRIVE_NODE_IDS)
        finally:
            watcher.shutdown()
            drives.send_signal(signal.SIGTERM)
            out, err = drives.communicate(timeout=60)
        result = last_json(out)
        for drive in result["drives"]:
            assert drive["was_enabled"]
            assert LOST_CONTROLLER & {code for _t, code in drive["emcy_sent"]}
            assert drive["cia402_state"] in SAFE_STATES, drive
            assert drive["power_stage"] != "torque"
