"""Bus options: python-can's conventions, the network allow-list, bounded opening."""

import argparse
import socket
import time

import pytest

from hostsim import busopts
from hostsim.cli import main as cli


def parse(*argv):
    parser = argparse.ArgumentParser()
    busopts.add_bus_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.fixture(autouse=True)
def no_user_can_config(monkeypatch, tmp_path):
    """python-can reads CAN_* and ~/.canrc: keep the machine's own out of these tests."""
    for name in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)


def test_options_as_python_can_logger_takes_them():
    args = parse(
        "-i",
        "virtual",
        "-c",
        "exo",
        "-b",
        "500000",
        "--bus-kwargs",
        "receive_own_messages=True",
        "x=0x10",
    )
    config = busopts.config_from_args(args)
    assert config["interface"] == "virtual" and config["channel"] == "exo"
    assert config["bitrate"] == 500000
    assert config["receive_own_messages"] is True and config["x"] == 16


def test_environment_variables_fill_what_the_options_leave(monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "from-env")
    config = busopts.config_from_args(parse())
    assert (config["interface"], config["channel"]) == ("virtual", "from-env")
    # the command line wins over the environment
    assert busopts.config_from_args(parse("-c", "mine"))["channel"] == "mine"


def test_a_socketcand_host_from_can_config_is_checked_like_one_typed(monkeypatch):
    monkeypatch.setenv(
        "CAN_CONFIG", '{"interface": "socketcand", "host": "192.0.2.1", "port": 29536}'
    )
    with pytest.raises(busopts.BusOptionError, match="not a loopback address"):
        busopts.config_from_args(parse())
    config = busopts.config_from_args(parse("--allow-non-loopback"))
    assert config["host"] == "192.0.2.1"


def test_a_config_file_is_read(tmp_path):
    (tmp_path / ".canrc").write_text("[default]\ninterface = virtual\nchannel = filed\n")
    assert busopts.config_from_args(parse())["channel"] == "filed"


@pytest.mark.parametrize(
    "config, allowed_with_flag",
    [
        ({"interface": "socketcand", "host": "10.1.2.3", "port": 1}, True),
        ({"interface": "socketcand", "host": "can-server.example", "port": 1}, True),
        ({"interface": "slcan", "channel": "socket://192.0.2.7:2000"}, True),
        ({"interface": "some_plugin", "channel": "x"}, True),
        ({"interface": "udp_multicast", "channel": "239.0.0.1"}, False),
    ],
)
def test_the_network_rule_is_an_allow_list(config, allowed_with_flag):
    with pytest.raises(busopts.BusOptionError):
        busopts.check_allowed(config)
    if allowed_with_flag:
        busopts.check_allowed(config, allow_non_loopback=True)
    else:
        with pytest.raises(busopts.BusOptionError, match="refused"):
            busopts.check_allowed(config, allow_non_loopback=True)


@pytest.mark.parametrize(
    "config",
    [
        {"interface": "socketcand", "host": "127.0.0.1", "port": 1},
        {"interface": "socketcand", "host": "localhost", "port": 1},
        {"interface": "socketcand", "host": "::1", "port": 1},
        {"interface": "slcan", "channel": "socket://127.0.0.1:2000"},
        {"interface": "slcan", "channel": "/dev/ttyACM0"},
        {"interface": "socketcan", "channel": "vcan0"},
        {"interface": "virtual", "channel": "x"},
    ],
)
def test_loopback_and_local_buses_are_allowed(config):
    busopts.check_allowed(config)


@pytest.mark.timeout(30)
def test_an_unreachable_socketcand_fails_within_the_timeout_with_one_line():
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(busopts.BusOptionError, match="cannot reach socketcand") as info:
        busopts.open_bus({"interface": "socketcand", "host": "127.0.0.1", "port": port}, 2.0)
    assert "\n" not in str(info.value)
    assert time.monotonic() - t0 < 10  # python-can alone retries for 10 s


@pytest.mark.timeout(30)
def test_a_server_that_never_answers_fails_within_the_timeout():
    with socket.create_server(("127.0.0.1", 0)) as server:  # accepts, never says < hi >
        port = server.getsockname()[1]
        with pytest.raises(busopts.BusOptionError, match="did not open within 1 s"):
            busopts.open_bus({"interface": "socketcand", "host": "127.0.0.1", "port": port}, 1.0)


def test_the_cli_refuses_a_remote_socketcand_mirror_with_exit_2(capsys):
    argv = ["run", "--duration", "0.1", "--mirror", "socketcand", "--bus-kwargs", "host=192.0.2.1"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("exohil: error: --mirror:") and "loopback" in err
    assert len(err.splitlines()) == 1


def test_bus_options_without_mirror_or_realtime_are_refused(capsys):
    assert cli.main(["run", "--duration", "0.1", "-i", "virtual"]) == 2
    assert "--mirror" in capsys.readouterr().err
