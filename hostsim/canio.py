"""The edge between exohil's frames and python-can: messages, log writers and mirrors.

Nodes and the lockstep bus speak protocol.frame.Frame; everything a person or another tool
sees goes through python-can: `can.Logger` picks the writer from the file name (.log candump,
.asc, .blf, .trc, .csv, .mf4 where asammdf is installed) and a mirror sends every delivered
frame to any python-can bus.

Timestamps are the lockstep bus's virtual time (whole microseconds) on a fixed epoch:
virtual time 0 is LOG_EPOCH_S, 2026-01-01T00:00:00Z. A fixed epoch keeps the same run
writing the same bytes, and gives tools the absolute times they expect (can-utils' log2asc
takes a timestamp of 0 s for "no start time yet").

Where python-can would write the wall clock or the output path, our writers write the epoch
instead: .asc's `date` and `Begin Triggerblock` lines are the epoch in UTC, 24-hour, with
three digits of milliseconds ("Thu Jan 01 00:00:00.000 2026", a form CANoe, python-can's
ASCReader and can-utils' asc2log all parse), and its frame times are virtual time; .trc names
the file without its folder; .mf4's start time and its file-history time are the epoch.

A write that fails (disk full, ENOSPC; or any OSError) raises LogWriteError out of the bus
listener, which ends the run; `close()` then cuts a text log back to its last whole line, so
what is on disk reads as a complete log of the frames up to that one.
"""

import datetime
import importlib.util
import os

import can

from protocol.frame import Frame

CHANNEL = "exohil0"
LOG_EPOCH_S = 1767225600  # 2026-01-01T00:00:00Z

LOG_SUFFIXES = (".log", ".asc", ".blf", ".trc", ".csv", ".mf4")


def message(frame: Frame, timestamp: float, channel: str | None = None) -> can.Message:
    """A frame as python-can's Message, stamped `timestamp` (s)."""
    return can.Message(
        timestamp=timestamp,
        arbitration_id=frame.can_id,
        data=b"" if frame.is_remote else frame.data,
        dlc=frame.dlc,
        is_extended_id=frame.is_extended,
        is_remote_frame=frame.is_remote,
        is_fd=frame.is_fd,
        channel=channel,
        check=False,
    )


def to_message(frame: Frame, now_us: int, channel: str = CHANNEL) -> can.Message:
    """A frame of virtual time now_us, as our logs stamp it (from LOG_EPOCH_S)."""
    return message(frame, LOG_EPOCH_S + now_us / 1e6, channel)


def from_message(msg: can.Message) -> Frame:
    return Frame(
        msg.arbitration_id,
        b"" if msg.is_remote_frame else bytes(msg.data),
        is_remote=msg.is_remote_frame,
        is_extended=msg.is_extended_id,
        is_fd=msg.is_fd,
        dlc=msg.dlc,
    )


def check_log_path(path: str) -> None:
    """Raise ValueError with a one-line reason if python-can cannot write this log file."""
    lower = path.lower()
    for suffix in (".gz",):
        if lower.endswith(suffix):
            lower = lower[: -len(suffix)]
    if not lower.endswith(LOG_SUFFIXES):
        raise ValueError(
            f"unsupported log format for {path!r}: use one of " + ", ".join(LOG_SUFFIXES)
        )
    if lower.endswith(".mf4") and importlib.util.find_spec("asammdf") is None:
        raise ValueError(f"{path!r}: .mf4 needs asammdf (pip install 'python-can[mf4]')")


LOG_EPOCH_UTC = datetime.datetime.fromtimestamp(LOG_EPOCH_S, tz=datetime.UTC)
# CANoe wants exactly three digits of milliseconds; 24-hour time without am/pm is the form
# asc2log reads (its am/pm branch is newer than some distributions' can-utils)
ASC_EPOCH_DATE = LOG_EPOCH_UTC.strftime("%a %b %d %H:%M:%S.000 %Y")


class EpochASCWriter(can.ASCWriter):
    """python-can's ASC writer with the log epoch as its date and the zero of its times.

    python-can dates the file from the wall clock and counts time from the first frame; here
    `date` and `Begin Triggerblock` are the epoch and every frame's time is its virtual time,
    so a reader that adds the two gets the same absolute times as the other formats."""

    def _format_header_datetime(self, _dt) -> str:
        return ASC_EPOCH_DATE

    def __init__(self, file, channel: int = 1, **kwargs):
        super().__init__(file, channel=channel, **kwargs)
        self.file.write(f"Begin Triggerblock {ASC_EPOCH_DATE}\n")
        self.header_written = True
        self.started = self.last_timestamp = float(LOG_EPOCH_S)
        self.log_event("Start of measurement")


class NamedTRCWriter(can.TRCWriter):
    """python-can's TRC writer, naming the file in its header without the folder (python-can
    writes the path it was given, so the same run written elsewhere differed)."""

    def __init__(self, file, channel: int = 1, **kwargs):
        super().__init__(file, channel=channel, **kwargs)
        if self.filepath is not None:
            self.filepath = os.path.basename(self.filepath)


def _epoch_mf4_writer(path: str):
    """python-can's MF4 writer with the epoch as its start time (python-can takes now()) and
    as the time of its file-history block (asammdf stamps the wall clock there at save)."""
    from asammdf.blocks.v4_blocks import FileHistory
    from can.io.mf4 import MF4Writer

    writer = MF4Writer(path)
    mdf = writer._mdf
    mdf.header.start_time = LOG_EPOCH_UTC
    writer._start_time = writer.last_timestamp = float(LOG_EPOCH_S)
    history = FileHistory(tz_offset=0, daylight_save_time=0)
    history.time_stamp = LOG_EPOCH_UTC  # its constructor takes the wall clock, whatever it is given
    history.comment = (
        "<FHcomment><TX>created</TX><tool_id>exohil</tool_id>"
        "<tool_vendor>exohil</tool_vendor><tool_version>1</tool_version></FHcomment>"
    )
    mdf.file_history.append(history)
    save = mdf.save

    def save_without_a_wall_clock_block(*args, **kwargs):
        kwargs["add_history_block"] = False
        return save(*args, **kwargs)

    mdf.save = save_without_a_wall_clock_block
    return writer


WRITERS = {
    "log": can.CanutilsLogWriter,
    "asc": EpochASCWriter,
    "blf": can.BLFWriter,
    "trc": NamedTRCWriter,
    "csv": can.CSVWriter,
}
# what can.Logger would pick by suffix, with our deterministic writers where they differ
_SUFFIX_WRITERS = {"." + fmt: cls for fmt, cls in WRITERS.items()}
_SUFFIX_WRITERS[".mf4"] = _epoch_mf4_writer
TEXT_FORMATS = ("log", "asc", "trc", "csv")


def _gzip_writer(path: str):
    """A text writer into a gzip file whose header holds no time (gzip.open writes now)."""
    import gzip
    import io

    fmt = log_format(path)
    if fmt not in TEXT_FORMATS:
        raise ValueError("only text logs compress: .log, .asc, .trc or .csv, then .gz")
    compressed = gzip.GzipFile(filename=path, mode="wb", mtime=0)
    return WRITERS[fmt](io.TextIOWrapper(compressed, encoding="ascii", newline=""))


class LogWriteError(OSError):
    """Writing the log failed (errno and strerror as the OSError that caused it)."""


def log_format(path: str) -> str:
    """The format key of a log path ('log', 'asc', ..., 'mf4'), after any .gz."""
    lower = path.lower()
    if lower.endswith(".gz"):
        lower = lower[:-3]
    return os.path.splitext(lower)[1].lstrip(".")


class FrameLogger:
    """Bus listener that writes every delivered frame through a python-can writer.

    The format comes from `fmt` (a key of WRITERS) or else from the file name's suffix."""

    def __init__(self, path: str, fmt: str | None = None):
        self.path = path
        if fmt is None:
            check_log_path(path)
            if path.lower().endswith(".gz"):
                self._writer = _gzip_writer(path)
                fmt = None  # compressed: not cut back line by line after a failure
            else:
                fmt = log_format(path)
                self._writer = _SUFFIX_WRITERS["." + fmt](path)
        elif fmt in WRITERS:
            self._writer = WRITERS[fmt](path)
        else:
            raise ValueError(f"unknown log format {fmt!r}: use one of " + ", ".join(WRITERS))
        self.format = fmt
        self.frames = 0
        self.error: OSError | None = None

    def __call__(self, frame: Frame, now_us: int, _sender: int) -> None:
        if self.error is not None:
            return
        try:
            self._writer.on_message_received(to_message(frame, now_us))
        except OSError as exc:
            self._fail(exc)
        self.frames += 1

    def _fail(self, exc: OSError):
        self.error = exc
        raise LogWriteError(exc.errno, exc.strerror, self.path) from exc

    def close(self) -> None:
        """Close the writer; after a failed write, keep the file readable up to the last whole
        frame. Raises LogWriteError if the final flush fails (and nothing failed before)."""
        try:
            self._writer.stop()
        except OSError as exc:
            if self.error is None:
                self.error = exc
                self._cut_to_last_line()
                raise LogWriteError(exc.errno, exc.strerror, self.path) from exc
        if self.error is not None:
            self._cut_to_last_line()

    def _cut_to_last_line(self) -> None:
        if self.format not in TEXT_FORMATS:
            return
        try:
            with open(self.path, "rb+") as f:
                size = f.seek(0, os.SEEK_END)
                tail = min(size, 1 << 16)
                f.seek(size - tail)
                end = f.read(tail).rfind(b"\n")
                f.truncate(size - tail + end + 1)
        except OSError:
            pass  # a device such as /dev/full, or a file gone: nothing to cut


class BusMirror:
    """Bus listener that copies every delivered frame to a python-can bus; counts the frames
    sent and the sends that failed (a full transmit queue, a closed socket)."""

    def __init__(self, bus: can.BusABC):
        self.bus = bus
        self.frames = 0
        self.errors = 0

    def __call__(self, frame: Frame, now_us: int, _sender: int) -> None:
        try:
            self.bus.send(to_message(frame, now_us))
        except (can.CanError, OSError):
            self.errors += 1
        else:
            self.frames += 1
