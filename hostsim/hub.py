"""A small socketcand-protocol server: one CAN bus per channel name, shared over TCP.

python-can's `socketcand` interface (and socketcand's other clients) join it: separate
processes then share a bus on a host without kernel CAN. What a client does and what it
expects, as python-can 4's client does it:

    server: < hi >                         on connect
    client: < open CHANNEL >     server: < ok >
    client: < rawmode >          server: < ok >
    client: < send 181 8 1 2 a ff 0 0 0 0 >       (id in hex, length, bytes in hex)
    server: < frame 181 1766000000.000123 01020AFF00000000 >   to every other client of
                                                     CHANNEL (id, wall-clock s.us, data)

A client receives the frames of the other clients on its channel, never its own (as a CAN
controller does not hear itself). Frames for a client are held for a short moment
(`join_delay_s`) after its `< ok >` to `< rawmode >` and then delivered in order: python-can
reads that `< ok >` with one recv() and would take a frame in the same read for a bad
answer, and a client may send as soon as it has joined (a drive's boot-up), so an answer to
its first frame must not be lost. `< echo >` is answered; other
socketcand modes (bcmmode, control mode) are answered with `< error ... >`.

A client that does not read is not waited for: past `max_backlog_bytes` of unsent data its
frames are dropped and counted (a real bus does not wait for a slow receiver either).

Binds to 127.0.0.1 by default; a non-loopback address needs allow_non_loopback=True. One
thread serves every client (selectors). Units: times in seconds, backlog in bytes.
"""

import contextlib
import selectors
import socket
import threading
import time

from hostsim.busopts import is_loopback_host

DEFAULT_PORT = 29536
DEFAULT_HOST = "127.0.0.1"


class HubError(ValueError):
    """The hub cannot start as asked (one line of text)."""


class _Client:
    __slots__ = (
        "sock",
        "inbuf",
        "outbuf",
        "channel",
        "joined_ns",
        "held",
        "peer",
        "dropped",
        "writing",
    )

    def __init__(self, sock, peer):
        self.sock = sock
        self.peer = peer
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.channel = None
        self.joined_ns = None  # rawmode: frames flow from this monotonic time on
        self.held: list[bytes] = []  # frames for it before joined_ns, delivered then
        self.dropped = 0
        self.writing = False  # registered for EVENT_WRITE: its socket's buffer was full


class SocketcandHub:
    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        allow_non_loopback: bool = False,
        join_delay_s: float = 0.05,
        max_backlog_bytes: int = 1 << 20,
    ):
        if not is_loopback_host(host) and not allow_non_loopback:
            raise HubError(
                f"{host!r} is not a loopback address: the hub serves CAN traffic to anyone "
                "who connects (pass --allow-non-loopback to serve it anyway)"
            )
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            self._server = socket.create_server((host, port), family=family, backlog=16)
        except OSError as exc:
            raise HubError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self._server.setblocking(False)
        self.host, self.port = self._server.getsockname()[:2]
        self.join_delay_ns = int(join_delay_s * 1e9)
        self.max_backlog_bytes = max_backlog_bytes
        self._sel = selectors.DefaultSelector()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._clients: dict[socket.socket, _Client] = {}
        self._stopping = False
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.clients_served = 0
        self.frames_in = 0
        self.frames_out = 0
        self.frames_dropped = 0
        self.bad_lines = 0

    # -- life ---------------------------------------------------------------------------
    def start(self) -> "SocketcandHub":
        self._sel.register(self._server, selectors.EVENT_READ, None)
        self._sel.register(self._wake_r, selectors.EVENT_READ, None)
        self._thread = threading.Thread(target=self._serve, name="exohil-hub", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stopping = True
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        if self._thread is not None:
            self._thread.join(timeout_s)
        for client in list(self._clients.values()):
            client.sock.close()
        self._clients.clear()
        self._server.close()
        self._wake_r.close()
        self._wake_w.close()

    def __enter__(self) -> "SocketcandHub":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def stats(self) -> dict:
        return {
            "address": "%s:%d" % (self.host, self.port),
            "clients_served": self.clients_served,
            "clients": len(self._clients),
            "frames_in": self.frames_in,
            "frames_out": self.frames_out,
            "frames_dropped": self.frames_dropped,
            "bad_lines": self.bad_lines,
        }

    def bus_kwargs(self, channel: str = "exohil") -> dict:
        """python-can's can.Bus arguments that join this hub on channel."""
        return {"interface": "socketcand", "channel": channel, "host": self.host, "port": self.port}

    # -- the loop -----------------------------------------------------------------------
    def _serve(self) -> None:
        try:
            while not self._stopping:
                for key, events in self._sel.select(self._release_held()):
                    sock = key.fileobj
                    if sock is self._server:
                        self._accept()
                    elif sock is self._wake_r:
                        self._wake_r.recv(64)
                    else:
                        client = self._clients.get(sock)
                        if client is None:
                            continue
                        if events & selectors.EVENT_READ:
                            self._read(client)
                        if events & selectors.EVENT_WRITE and sock in self._clients:
                            self._flush(client)
        except BaseException as exc:  # kept for the owner; the hub must not die silently
            self.error = exc

    def _release_held(self):
        """Deliver the held frames of clients whose join moment has passed; the time to
        the next such moment (s), or None when nothing is held."""
        now = time.monotonic_ns()
        wait_ns = None
        for client in list(self._clients.values()):
            if not client.held:
                continue
            if now >= client.joined_ns:
                held, client.held = client.held, []
                for line in held:
                    self._queue(client, line)
            else:
                left = client.joined_ns - now
                wait_ns = left if wait_ns is None else min(wait_ns, left)
        return None if wait_ns is None else wait_ns / 1e9

    def _accept(self) -> None:
        try:
            sock, peer = self._server.accept()
        except BlockingIOError:
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        client = _Client(sock, peer)
        self._clients[sock] = client
        self._sel.register(sock, selectors.EVENT_READ, None)
        self.clients_served += 1
        self._queue(client, b"< hi >")

    def _drop(self, client: _Client) -> None:
        self._clients.pop(client.sock, None)
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(client.sock)
        client.sock.close()

    def _read(self, client: _Client) -> None:
        try:
            data = client.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(client)
            return
        buf = client.inbuf
        buf += data
        start = 0
        while True:
            lt = buf.find(b"<", start)
            if lt < 0:
                start = len(buf)
                break
            gt = buf.find(b">", lt)
            if gt < 0:
                start = lt
                break
            self._command(client, bytes(buf[lt + 1 : gt]).split())
            if client.sock not in self._clients:
                return
            start = gt + 1
        del buf[:start]
        if len(buf) > 4096:  # no '>' in sight: not a socketcand client
            self._drop(client)

    def _command(self, client: _Client, words: list[bytes]) -> None:
        if not words:
            self.bad_lines += 1
            return
        verb = words[0]
        if verb == b"send" and client.joined_ns is not None:
            self._send(client, words)
        elif verb == b"open" and len(words) == 2:
            client.channel = words[1]
            self._queue(client, b"< ok >")
        elif verb == b"rawmode" and client.channel is not None:
            client.joined_ns = time.monotonic_ns() + self.join_delay_ns
            self._queue(client, b"< ok >")
        elif verb == b"echo":
            self._queue(client, b"< echo >")
        else:
            self.bad_lines += 1
            self._queue(client, b"< error unsupported command >")

    def _send(self, sender: _Client, words: list[bytes]) -> None:
        try:
            can_id = int(words[1], 16)
            length = int(words[2], 16)
            data = bytes(int(w, 16) for w in words[3 : 3 + length])
        except (IndexError, ValueError):
            self.bad_lines += 1
            return
        if len(data) != length or length > 64:
            self.bad_lines += 1
            return
        self.frames_in += 1
        extended = len(words[1]) > 3 or can_id > 0x7FF
        ident = "%08X" % (can_id & 0x1FFFFFFF) if extended else "%03X" % can_id
        now_ns = time.time_ns()
        line = (
            "< frame %s %d.%06d %s >"
            % (ident, now_ns // 10**9, now_ns // 1000 % 10**6, data.hex().upper())
        ).encode("ascii")
        mono = time.monotonic_ns()
        for client in list(self._clients.values()):
            if client is sender or client.channel != sender.channel or client.joined_ns is None:
                continue
            if mono < client.joined_ns:  # joining: held, delivered when it has joined
                client.held.append(line)  # the serve loop's select times the release
                continue
            if len(client.outbuf) > self.max_backlog_bytes:
                client.dropped += 1
                self.frames_dropped += 1
                continue
            self.frames_out += 1
            self._queue(client, line)

    def _queue(self, client: _Client, line: bytes) -> None:
        pending = bool(client.outbuf)
        client.outbuf += line
        if not pending:
            self._flush(client)

    def _flush(self, client: _Client) -> None:
        try:
            sent = client.sock.send(client.outbuf)
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError:
            self._drop(client)
            return
        del client.outbuf[:sent]
        writing = bool(client.outbuf)
        if writing != client.writing:
            client.writing = writing
            events = selectors.EVENT_READ | (selectors.EVENT_WRITE if writing else 0)
            self._sel.modify(client.sock, events, None)
