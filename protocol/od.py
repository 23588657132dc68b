"""A node's object dictionary at run time: values from the spec, SDO access checks.

Values start at the spec's defaults (protocol/objects.py) for the node id. `sdo_read` and
`sdo_write` apply what CiA 301 asks of an SDO server (existence, access, length, range and
the entry's implemented `values`) and return an abort code (0 for success). The owning
device adds its own knowledge through two hooks:

    live(index, subindex) -> value or None   a value the device computes (statusword ...)
    guard(index, subindex, value) -> abort   0 to accept a write, else the abort code
                                             (e.g. ABORT_DEVICE_STATE while enabled)
    on_write(index, subindex, value)         after an accepted SDO write (to re-read
                                             parameters the device caches)

Plain Python, MicroPython-compatible.
"""

import struct

from protocol import objects, sdo


class ObjectDictionary:
    def __init__(self, node_id, entries=objects.ENTRIES):
        self.node_id = node_id
        self.entries = {}
        self.indices = {}
        self.values = {}
        for e in entries:
            key = (e.index, e.subindex)
            self.entries[key] = e
            self.indices[e.index] = True
            self.values[key] = e.default_for(node_id)
        self.live = None
        self.guard = None
        self.on_write = None
        self.writes = 0

    def get(self, index, subindex=0):
        return self.values[(index, subindex)]

    def set(self, index, subindex, value):
        """Device-side update, no SDO checks; the value must fit the entry's range."""
        e = self.entries[(index, subindex)]
        if not e.minimum <= value <= e.maximum:
            raise ValueError("value out of range for 0x%04X:%d" % (index, subindex))
        self.values[(index, subindex)] = value

    def _lookup(self, index, subindex):
        e = self.entries.get((index, subindex))
        if e is not None:
            return 0, e
        if index in self.indices:
            return sdo.ABORT_NO_SUBINDEX, None
        return sdo.ABORT_NO_OBJECT, None

    def sdo_read(self, index, subindex):
        """(abort code, little-endian bytes)."""
        code, e = self._lookup(index, subindex)
        if code:
            return code, b""
        if e.access == objects.WO:
            return sdo.ABORT_WRITE_ONLY, b""
        value = None
        if self.live is not None:
            value = self.live(index, subindex)
        if value is None:
            value = self.values[(index, subindex)]
        fmt = "<" + objects.TYPE_INFO[e.data_type][3]
        return 0, struct.pack(fmt, value)

    def sdo_write(self, index, subindex, data4, n):
        """Write from an expedited download; n = data size in bytes, -1 if not indicated."""
        code, e = self._lookup(index, subindex)
        if code:
            return code
        if e.access in (objects.RO, objects.CONST):
            return sdo.ABORT_READ_ONLY
        size = e.size
        if n >= 0:
            if n > size:
                return sdo.ABORT_LENGTH_HIGH
            if n < size:
                return sdo.ABORT_LENGTH_LOW
        fmt = "<" + objects.TYPE_INFO[e.data_type][3]
        value = struct.unpack(fmt, bytes(data4[:size]))[0]
        if value > e.maximum:
            return sdo.ABORT_VALUE_HIGH
        if value < e.minimum:
            return sdo.ABORT_VALUE_LOW
        if e.values is not None and value not in e.values:
            return sdo.ABORT_VALUE_RANGE
        if self.guard is not None:
            code = self.guard(index, subindex, value)
            if code:
                return code
        self.values[(index, subindex)] = value
        self.writes += 1
        if self.on_write is not None:
            self.on_write(index, subindex, value)
        return 0


def encode(index, subindex, value):
    """Little-endian bytes of a value for the entry at (index, subindex), range-checked."""
    e = objects.entry(index, subindex)
    if e is None:
        raise ValueError("no object 0x%04X:%d" % (index, subindex))
    if not e.minimum <= value <= e.maximum:
        raise ValueError("value out of range for 0x%04X:%d" % (index, subindex))
    return struct.pack("<" + objects.TYPE_INFO[e.data_type][3], value)


def decode(index, subindex, data):
    e = objects.entry(index, subindex)
    if e is None or len(data) != e.size:
        return None
    return struct.unpack("<" + objects.TYPE_INFO[e.data_type][3], bytes(data))[0]
