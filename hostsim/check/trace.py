"""Reading a CAN trace, frame by frame, with python-can's readers, in constant memory.

`open_trace(path)` returns a `Trace`: iterate it for (time_us, can.Message), time from
the first frame's timestamp, integer microseconds. Formats are python-can's by suffix
(.log candump, .asc, .blf, .trc, .csv; .gz of a text one; .mf4 where asammdf is
installed, read in chunks of 1000 records). A file python-can cannot open or parse raises
TraceError (the CLI's exit status 2).

Whether the file was cut off is judged before reading (`Trace.truncated`, the TRACE-WHOLE
rule): a text log must end in a newline (its last record is otherwise dropped, so that a
half line is not read as a short frame) and an ASC log in "End TriggerBlock"; a BLF file
must be as long as its header says.
"""

import contextlib
import io
import os

import can

SUFFIXES = (".log", ".asc", ".blf", ".trc", ".csv", ".mf4")
_TEXT = (".log", ".asc", ".trc", ".csv")
_READERS = {
    ".log": can.CanutilsLogReader,
    ".asc": can.ASCReader,
    ".blf": can.BLFReader,
    ".trc": can.TRCReader,
    ".csv": can.CSVReader,
    ".mf4": None,  # python-can's MF4Reader, imported when used (it needs asammdf)
}


class TraceError(Exception):
    """The trace cannot be read; the message is one line."""


class _Prefix(io.RawIOBase):
    """The first `limit` bytes of a file: a text log without its unfinished last line."""

    def __init__(self, raw, limit):
        self.raw = raw
        self.left = limit

    def readable(self):
        return True

    def readinto(self, buffer):
        n = min(len(buffer), self.left)
        if n <= 0:
            return 0
        data = self.raw.read(n)
        buffer[: len(data)] = data
        self.left -= len(data)
        return len(data)

    def close(self):
        self.raw.close()
        super().close()


def _suffix(path):
    lower = path.lower()
    if lower.endswith(".gz"):
        lower = lower[:-3]
    return os.path.splitext(lower)[1], path.lower().endswith(".gz")


def _last_whole_line(path):
    """(size, end of the last complete line) of a plain text file."""
    with open(path, "rb") as f:
        size = f.seek(0, os.SEEK_END)
        tail = min(size, 1 << 16)
        f.seek(size - tail)
        chunk = f.read(tail)
    return size, size - tail + chunk.rfind(b"\n") + 1, chunk


class Trace:
    def __init__(self, path):
        self.path = path
        suffix, gz = _suffix(path)
        if suffix not in _READERS:
            raise TraceError(
                f"cannot read {path!r}: not a trace python-can reads by its name "
                "(.log, .asc, .blf, .trc, .csv, .mf4)"
            )
        if not os.path.isfile(path):
            raise TraceError(f"cannot read {path!r}: no such file")
        self.suffix = suffix
        self.truncated = None  # None: whole; else the reason
        self.frames = 0
        self.bytes = os.path.getsize(path)
        self._file = None
        try:
            self._reader = self._open(path, suffix, gz)
        except TraceError:
            raise
        except Exception as exc:  # python-can's readers raise many kinds on a bad file
            raise TraceError(f"cannot read {path!r}: {exc}") from None

    def _open(self, path, suffix, gz):
        if gz:
            if suffix not in _TEXT:
                raise TraceError(f"cannot read {path!r}: only text traces may be gzipped")
            import gzip

            self._file = io.TextIOWrapper(gzip.open(path, "rb"), encoding="latin-1")  # noqa: SIM115
            return _READERS[suffix](self._file)
        if suffix in _TEXT:
            size, whole, chunk = _last_whole_line(path)
            if whole < size:
                self.truncated = f"the last {size - whole} bytes are an unfinished line"
            elif suffix == ".asc" and b"end triggerblock" not in chunk[-64:].lower():
                self.truncated = "no End TriggerBlock line at its end"
            raw = _Prefix(open(path, "rb"), whole)  # noqa: SIM115 (closed by close())
            self._file = io.TextIOWrapper(io.BufferedReader(raw), encoding="latin-1")
            return _READERS[suffix](self._file)
        if suffix == ".mf4":
            from can.io.mf4 import MF4Reader  # needs asammdf (python-can[mf4])

            return MF4Reader(path)
        reader = can.BLFReader(path)
        if reader.file_size and reader.file_size > self.bytes:
            self.truncated = f"{self.bytes} of the {reader.file_size} bytes its header gives"
        return reader

    def __iter__(self):
        t0 = None
        try:
            for msg in self._reader:
                t = round(msg.timestamp * 1e6)
                if t0 is None:
                    t0 = t
                self.frames += 1
                yield t - t0, msg
        except Exception as exc:  # a reader's own error on a bad record, whatever its kind
            raise TraceError(
                f"cannot read {self.path!r} after frame {self.frames}: {exc}"
            ) from None
        finally:
            self.close()

    def close(self):
        with contextlib.suppress(Exception):  # already closed, or a reader without stop()
            self._reader.stop()
        if self._file is not None:
            self._file.close()


def open_trace(path) -> Trace:
    return Trace(path)
