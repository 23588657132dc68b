"""A log of a real-time run: python-can's writers, wall-clock timestamps as received.

Unlike the lockstep logs (hostsim/canio.py, virtual time on a fixed epoch), a real-time log
holds the time each frame crossed the bus, in seconds since the Unix epoch, as python-can's
own writers write them (`can.Logger` picks the writer by suffix). `close()` stops the
writer, which flushes it; a text log is cut back to its last whole line if a write failed,
so that what is on disk reads back whole.
"""

import can

from hostsim.canio import LogWriteError, check_log_path


class WallClockLog:
    def __init__(self, path: str):
        check_log_path(path)
        self.path = path
        self._writer = can.Logger(path)
        self.frames = 0
        self.error: OSError | None = None

    def on_message(self, msg: can.Message) -> None:
        if self.error is not None:
            return
        try:
            self._writer.on_message_received(msg)
        except OSError as exc:
            self.error = exc
            return
        self.frames += 1

    def close(self) -> None:
        try:
            self._writer.stop()
        except OSError as exc:
            self.error = self.error or exc
        if self.error is not None:
            _cut_to_last_line(self.path)
            raise LogWriteError(self.error.errno, self.error.strerror, self.path)


def _cut_to_last_line(path: str) -> None:
    if path.lower().endswith((".blf", ".mf4", ".gz")):
        return
    try:
        with open(path, "rb+") as f:
            data = f.read()
            f.truncate(data.rfind(b"\n") + 1)
    except OSError:
        pass
