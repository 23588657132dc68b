"""`exohil hub`: serve the socketcand protocol so that processes share a CAN bus over TCP.

    exohil hub [--port P] [--host H --allow-non-loopback] [--duration S]

Binds 127.0.0.1 (port 29536, socketcand's, by default; 0 picks a free one) and prints one
line saying where it listens and how python-can joins it, then serves until SIGINT or
SIGTERM (or --duration) and prints what it carried. A non-loopback --host needs
--allow-non-loopback: anybody who can connect reads and writes the bus. docs/realtime.md.
"""

import json
import signal
import sys
import threading

from hostsim.cli import args as cli_args


def register(sub) -> None:
    p = sub.add_parser(
        "hub",
        help="serve a CAN bus over the socketcand protocol on loopback",
        description="Serve the socketcand protocol (python-can's `socketcand` interface) so "
        "that processes on this host share CAN buses, one per channel name.",
    )
    p.add_argument(
        "--port",
        type=cli_args.integer_in("port", 0, 65535),
        default=29536,
        metavar="P",
        help="TCP port (default 29536; 0: a free port, printed)",
    )
    p.add_argument("--host", default="127.0.0.1", metavar="H", help="address (127.0.0.1)")
    p.add_argument(
        "--allow-non-loopback",
        action="store_true",
        help="allow a --host that is not a loopback address",
    )
    p.add_argument(
        "--duration",
        type=cli_args.seconds,
        default=None,
        metavar="S",
        help="stop after S seconds (default: at SIGINT/SIGTERM)",
    )
    p.add_argument("--json", action="store_true", help="print the closing statistics as JSON")
    p.set_defaults(func=cmd_hub)


def cmd_hub(args) -> int:
    from hostsim.cli.main import UsageError
    from hostsim.hub import HubError, SocketcandHub

    try:
        hub = SocketcandHub(args.host, args.port, args.allow_non_loopback)
    except HubError as exc:
        raise UsageError(str(exc)) from None
    done = threading.Event()

    def handler(_signum, _frame):
        done.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    hub.start()
    try:
        print(
            "exohil hub: socketcand on %s:%d; join with -i socketcand -c CHANNEL "
            "--bus-kwargs host=%s port=%d" % (hub.host, hub.port, hub.host, hub.port),
            flush=True,
        )
        done.wait(args.duration)
    finally:
        hub.stop()
        for sig, old in previous.items():
            signal.signal(sig, old)
    stats = hub.stats()
    if args.json:
        print(json.dumps(stats, sort_keys=True))
    else:
        print(
            "exohil hub: %(clients_served)d clients, %(frames_in)d frames in, "
            "%(frames_out)d out, %(frames_dropped)d dropped" % stats
        )
    if hub.error is not None:
        print(f"exohil: hub failed: {hub.error!r}", file=sys.stderr)
        return 1
    return 0
