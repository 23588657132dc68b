"""exohil hub: python-can's socketcand clients share a bus through it."""

import subprocess
import sys
import time

import can
import pytest

from hostsim import busopts
from hostsim.hub import HubError, SocketcandHub


def recv_all(bus, n, timeout_s=5.0):
    got = []
    end = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < end:
        msg = bus.recv(0.1)
        if msg is not None:
            got.append(msg)
    return got


@pytest.mark.timeout(60)
def test_two_python_can_clients_exchange_frames():
    with SocketcandHub(port=0) as hub:
        a = busopts.open_bus(hub.bus_kwargs("exohil"))
        b = busopts.open_bus(hub.bus_kwargs("exohil"))
        other = busopts.open_bus(hub.bus_kwargs("elsewhere"))
        try:
            time.sleep(0.2)  # past the hub's join delay
            sent = [
                can.Message(
                    arbitration_id=0x181, data=bytes([1, 2, 0x0A, 0xFF]), is_extended_id=False
                ),
                can.Message(arbitration_id=0x080, data=b"", is_extended_id=False),
                can.Message(arbitration_id=0x1ABCDEF, data=bytes(8), is_extended_id=True),
            ]
            for msg in sent:
                a.send(msg)
            b.send(can.Message(arbitration_id=0x201, data=b"\x0f\x00", is_extended_id=False))
            got = recv_all(b, 3)
            assert [(m.arbitration_id, bytes(m.data), m.is_extended_id) for m in got] == [
                (m.arbitration_id, bytes(m.data), m.is_extended_id) for m in sent
            ]
            back = recv_all(a, 1)
            assert [(m.arbitration_id, bytes(m.data)) for m in back] == [(0x201, b"\x0f\x00")]
            assert abs(back[0].timestamp - time.time()) < 60  # wall-clock stamps
            # a client never hears itself, nor another channel
            assert a.recv(0.2) is None and other.recv(0.2) is None
            assert hub.stats()["frames_in"] == 4 and hub.error is None
        finally:
            for bus in (a, b, other):
                bus.shutdown()


@pytest.mark.timeout(60)
def test_a_frame_sent_while_a_client_joins_reaches_it_once_joined():
    # a drive sends its boot-up as soon as its bus is open, and a master answers at once:
    # the answer must reach the drive although it arrives within the drive's join moment
    with SocketcandHub(port=0, join_delay_s=0.3) as hub:
        master = busopts.open_bus(hub.bus_kwargs("exohil"))
        try:
            time.sleep(0.4)  # the master has joined
            drive = busopts.open_bus(hub.bus_kwargs("exohil"))
            try:
                master.send(can.Message(arbitration_id=0x602, data=bytes(8), is_extended_id=False))
                got = recv_all(drive, 1)
                assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x602, bytes(8))]
            finally:
                drive.shutdown()
        finally:
            master.shutdown()


def test_the_hub_refuses_a_non_loopback_address_unless_told():
    with pytest.raises(HubError, match="not a loopback address"):
        SocketcandHub("0.0.0.0", 0)


@pytest.mark.timeout(60)
def test_exohil_hub_serves_until_its_duration_and_refuses_a_public_host():
    out = subprocess.run(
        [sys.executable, "-m", "hostsim.cli", "hub", "--host", "0.0.0.0", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 2
    assert out.stderr.startswith("exohil: error:") and "--allow-non-loopback" in out.stderr
    out = subprocess.run(
        [sys.executable, "-m", "hostsim.cli", "hub", "--port", "0", "--duration", "0.5"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 0, out.stderr
    assert "socketcand on 127.0.0.1:" in out.stdout and "0 frames in" in out.stdout
