"""Bad input to the real-time commands: one line on stderr, exit status 2, nothing runs."""

import socket

import pytest

from hostsim.cli import main as cli


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "--realtime", "-i", "virtual", "-c", "x"], "inside one process"),
        (["run", "--realtime", "--fault", "runaway:1@3s"], "--fault is for lockstep"),
        (["run", "--realtime", "-i", "udp_multicast", "-c", "239.0.0.1"], "refused"),
        (["node", "drives", "-i", "socketcand", "--bus-kwargs", "host=10.0.0.9"], "loopback"),
        (["node", "controller", "-i", "virtual"], "inside one process"),
        (["node", "drives", "--bus-kwargs", "port"], "KEY=VALUE"),
    ],
)
def test_refusals_are_one_line_and_status_2(capsys, argv, words):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("exohil: error:") and words in err and err.count("\n") == 1


@pytest.mark.timeout(30)
def test_a_node_whose_hub_is_not_there_says_so(capsys):
    port = free_port()
    argv = ["node", "drives", "-i", "socketcand", "--bus-kwargs", "host=127.0.0.1", f"port={port}"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("exohil: error: cannot reach socketcand at 127.0.0.1:")
