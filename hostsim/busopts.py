"""Bus options with python-can's conventions, the network allow-list and opening a bus.

Every exohil command that opens a python-can bus takes the options `python -m can.logger`
takes: -i/--interface, -c/--channel, -b/--bitrate and --bus-kwargs KEY=VALUE ...; what they
leave out comes from python-can's configuration (`can.util.load_config`: the CAN_INTERFACE,
CAN_CHANNEL, CAN_BITRATE and CAN_CONFIG environment variables, then ~/.canrc, ~/.can or
/etc/can.conf, section [default]).

The network rule is an allow-list, applied to the configuration as resolved (so a host that
came from a config file or CAN_CONFIG is checked as one typed on the command line):
- local interfaces (virtual, socketcan, the USB and PCI adapters python-can ships) are allowed;
- socketcand is allowed to a loopback host (127.0.0.0/8, ::1, localhost) only, unless
  --allow-non-loopback is given;
- a serial channel given as a URL (slcan's socket://host:port) counts as network and follows
  the same rule;
- udp_multicast is always refused: on a typical host multicast leaves by the external
  interface, so CAN traffic would reach the LAN;
- any other interface (a plugin) is refused unless --allow-non-loopback is given.

Opening is bounded: a socketcand host is first probed by TCP with a timeout (python-can's own
client retries for 10 s, and an unreachable host holds each attempt for the kernel's SYN
timeout), and the bus itself must open within the same timeout. Failures are BusOptionError
with one line of text, which the CLI prints as "exohil: error: ..." with exit status 2.

Units: bitrate in bit/s, timeouts in seconds.
"""

import argparse
import ipaddress
import logging
import socket
import threading
import urllib.parse

# interfaces that reach no network: the in-process bus, the kernel's CAN and adapters
LOCAL_INTERFACES = frozenset(
    {
        "virtual",
        "socketcan",
        "canalystii",
        "cantact",
        "etas",
        "gs_usb",
        "iscan",
        "ixxat",
        "kvaser",
        "neousys",
        "neovi",
        "nican",
        "nixnet",
        "pcan",
        "robotell",
        "seeedstudio",
        "serial",
        "slcan",
        "systec",
        "usb2can",
        "vector",
    }
)
SERIAL_INTERFACES = frozenset({"serial", "slcan", "robotell", "seeedstudio"})
REFUSED_INTERFACES = {
    "udp_multicast": "udp_multicast is refused: multicast leaves this host by its external "
    "interface, onto the LAN; use `exohil hub` (socketcand on 127.0.0.1) or vcan0",
}
DEFAULT_SOCKETCAND_PORT = 29536
DEFAULT_OPEN_TIMEOUT_S = 5.0
# `exohil hub`'s default: what the real-time commands use when nothing names a bus
HUB_DEFAULT = {"interface": "socketcand", "channel": "exohil", "host": "127.0.0.1", "port": 29536}


class BusOptionError(ValueError):
    """A bus configuration that is refused or could not be opened (one line of text)."""


def add_bus_arguments(parser: argparse.ArgumentParser, bitrate: bool = True) -> None:
    """-i/-c/-b/--bus-kwargs/--allow-non-loopback/--bus-timeout, as python-can's logger has
    them. bitrate=False leaves -b/--bitrate to the caller (exohil run has its own)."""
    group = parser.add_argument_group(
        "bus options (python-can's; unset ones come from CAN_* variables or ~/.canrc)"
    )
    group.add_argument(
        "-i",
        "--interface",
        default=None,
        metavar="NAME",
        help="python-can interface: socketcand, socketcan, virtual, pcan, kvaser, ...",
    )
    group.add_argument(
        "-c",
        "--channel",
        default=None,
        metavar="CHANNEL",
        help="channel of the interface, e.g. vcan0, can0, or the hub's channel name",
    )
    if bitrate:
        group.add_argument(
            "-b",
            "--bitrate",
            type=_bitrate,
            default=None,
            metavar="BPS",
            help="bit rate of the bus in bit/s (where the interface sets one)",
        )
    group.add_argument(
        "--bus-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        type=_key_value,
        help="more arguments for the interface, e.g. host=127.0.0.1 port=29536 "
        "(numbers and True/False are converted)",
    )
    group.add_argument(
        "--allow-non-loopback",
        action="store_true",
        help="allow a bus that reaches beyond this host (a socketcand server elsewhere, "
        "an interface not on exohil's allow-list); udp_multicast stays refused",
    )
    group.add_argument(
        "--bus-timeout",
        type=_timeout,
        default=DEFAULT_OPEN_TIMEOUT_S,
        metavar="S",
        help="seconds to wait for the bus to open (default %g)" % DEFAULT_OPEN_TIMEOUT_S,
    )


def _bitrate(text: str) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"bitrate is not a whole number: {text!r}") from None
    if not 10_000 <= value <= 8_000_000:
        raise argparse.ArgumentTypeError(f"bitrate {text} is outside 10000..8000000 bit/s")
    return value


def _timeout(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"bus timeout is not a number: {text!r}") from None
    if not 0 < value <= 600:
        raise argparse.ArgumentTypeError(f"bus timeout must be in (0, 600] s: {text}")
    return value


def parse_value(text: str):
    """python-can's reading of a KEY=VALUE value: int, float, True/False, else the text."""
    if text in ("True", "true"):
        return True
    if text in ("False", "false"):
        return False
    try:
        return int(text, 0)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _key_value(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"--bus-kwargs wants KEY=VALUE, got {text!r}")
    return key, parse_value(value)


def bus_requested(args) -> bool:
    """True if any bus option was given on the command line."""
    return bool(args.interface or args.channel or args.bus_kwargs)


def config_from_args(args, bitrate: int | None = None, default: dict | None = None) -> dict:
    """The bus configuration the options ask for, completed by python-can's configuration
    sources (environment, config files), else `default`; raises BusOptionError if nothing
    names an interface, python-can does not know it, or the network rule refuses it."""
    import can

    given = dict(args.bus_kwargs)
    if args.interface:
        given["interface"] = args.interface
    if args.channel:
        given["channel"] = args.channel
    rate = getattr(args, "bitrate", None) if bitrate is None else bitrate
    if rate is not None:
        given["bitrate"] = rate
    try:
        config = dict(can.util.load_config(config=given))
    except can.CanInterfaceNotImplementedError as exc:
        if given.get("interface") is not None or default is None:
            if given.get("interface") is None:
                raise BusOptionError(
                    "no bus interface: give -i/--interface (or CAN_INTERFACE, or ~/.canrc)"
                ) from None
            raise BusOptionError(f"bus configuration: {exc}") from None
        config = dict(can.util.load_config(config=dict(default, **given)))
    except ValueError as exc:
        raise BusOptionError(f"bus configuration: {exc}") from None
    check_allowed(config, args.allow_non_loopback)
    return config


def is_loopback_host(host) -> bool:
    if host is None:
        return False
    text = str(host).strip("[]")
    if text == "localhost":
        return True
    try:
        return ipaddress.ip_address(text).is_loopback
    except ValueError:
        return False  # a name other than localhost: we do not resolve it to decide


def check_allowed(config: dict, allow_non_loopback: bool = False) -> None:
    """Raise BusOptionError if the network rule refuses this configuration."""
    interface = config.get("interface")
    if interface in REFUSED_INTERFACES:
        raise BusOptionError(REFUSED_INTERFACES[interface])
    escape = " (pass --allow-non-loopback to allow it)"
    if interface == "socketcand":
        host = config.get("host")
        if host is None:
            raise BusOptionError("socketcand needs a host: --bus-kwargs host=127.0.0.1 port=N")
        if not is_loopback_host(host) and not allow_non_loopback:
            raise BusOptionError(f"socketcand host {host!r} is not a loopback address" + escape)
        return
    if interface in SERIAL_INTERFACES:
        channel = str(config.get("channel") or "")
        if "://" in channel:
            host = urllib.parse.urlsplit(channel).hostname
            if not is_loopback_host(host) and not allow_non_loopback:
                raise BusOptionError(f"{interface} channel {channel!r} is not on loopback" + escape)
        return
    if interface in LOCAL_INTERFACES:
        return
    if not allow_non_loopback:
        raise BusOptionError(f"interface {interface!r} is not on exohil's allow-list" + escape)


def check_shared(config: dict) -> None:
    """Raise BusOptionError for a bus other processes cannot join (python-can's virtual
    bus lives inside one process)."""
    if config.get("interface") == "virtual":
        raise BusOptionError(
            "the virtual interface is inside one process: the other side would hear "
            "nothing; use the hub (socketcand on 127.0.0.1) or vcan0"
        )


def describe(config: dict) -> str:
    """One line naming the bus, for summaries: 'socketcand exohil@127.0.0.1:29536'."""
    interface = config.get("interface")
    channel = config.get("channel")
    text = f"{interface} {channel}" if channel is not None else str(interface)
    if interface == "socketcand":
        text += "@%s:%s" % (config.get("host"), config.get("port", DEFAULT_SOCKETCAND_PORT))
    if config.get("bitrate"):
        text += " %d bit/s" % config["bitrate"]
    return text


def _probe_tcp(host, port, timeout_s: float) -> None:
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError) as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise BusOptionError(f"cannot reach socketcand at {host}:{port}: {reason}") from None


def open_bus(config: dict, timeout_s: float = DEFAULT_OPEN_TIMEOUT_S, **extra):
    """can.Bus(**config) within timeout_s, or BusOptionError with one line of reason."""
    import can

    config = dict(config, **extra)
    if config.get("interface") == "socketcand":
        config.setdefault("port", DEFAULT_SOCKETCAND_PORT)
        config.setdefault("channel", "can0")
        config.setdefault("tcp_tune", True)  # TCP_NODELAY: no Nagle wait between frames
        # its client warns on stderr for every frame split across two TCP reads
        logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
        _probe_tcp(config.get("host"), config["port"], timeout_s)
    box: dict = {}

    def opener():
        try:
            box["bus"] = can.Bus(**config)
        except BaseException as exc:  # reported below, in the caller's thread
            box["error"] = exc

    # a hung open (a server that accepts and never answers, a stuck driver) is left behind
    # in its daemon thread: the command reports it and exits
    thread = threading.Thread(target=opener, name="exohil-bus-open", daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        raise BusOptionError(f"bus {describe(config)} did not open within {timeout_s:g} s")
    if "error" in box:
        exc = box["error"]
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BusOptionError(f"cannot open bus {describe(config)}: {text}")
    return box["bus"]
