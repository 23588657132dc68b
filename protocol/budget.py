"""Host-only: the CAN bus budget of the exohil control cycle, classic CAN or CAN FD.

Never imported by firmware. `bus_budget()` derives the steady-state traffic of one control
cycle from the spec (protocol/objects.py, protocol/pdo.py, protocol/ids.py), not from a
hand-written frame list:

- SYNC (ids.SYNC): one per cycle; 0 data bytes, or 1 with a SYNC counter (0x1019 > 0, the
  contract's default).
- RPDO1 per drive: PdoLayout RPDO1.length bytes; 0x1400.2 is synchronous (0..240), so
  the controller sends one per drive and cycle and the drive applies it at the next SYNC.
- TPDO1 and TPDO2 per drive: PdoLayout .length bytes; the share per cycle follows the
  transmission type 0x1800.2 / 0x1801.2: n = 1..240 -> 1/n (TPDO1 1, TPDO2 1/10);
  0 (acyclic synchronous) -> at most 1; 252/253 (on RTR only) -> 0; 254/255 (event) -> one
  per inhibit time 0x18xx.3 (an upper bound), refused when the inhibit time is 0.
- Heartbeats of the four drives and of the controller: 1 byte every 0x1017 (default
  100 ms; the controller is counted with the same period).
- EMCY, SDO and NMT are listed with their sizes and zero frames per cycle (steady state).

Per frame type: data bytes, bits with no stuff bits at all ("nominal", the lower bound),
bits with the most stuff bits any content can cause ("worst"), frames per cycle, and the
bus time; then totals per cycle and the load in percent of the bus at the cycle rate. The
worst-case load is the one that must stay under the limit (default 60 %): `check()`.
`exact_bits_per_cycle()` counts the same frames per cycle with a given content, each frame's
real stuff bits from protocol/busload.py (docs/protocol.md quotes it beside the worst case).

Classic CAN (11-bit identifiers): bits from protocol/busload.py, frame_bits_nominal() and
frame_bits_worst_case(): SOF to CRC sequence 34 + 8n bits, + (34 + 8n - 1) // 4 stuff bits
in the worst case, CRC delimiter, ACK slot and delimiter, 7-bit EOF and 3-bit intermission:
47 + 8n nominal, 55 + 10n worst (135 bits for 8 bytes).

CAN FD (ISO 11898-1:2015 FD base format with bit-rate switch), counted as:

    arbitration phase, at the nominal bitrate:
        SOF 1, identifier 11, RRS 1, IDE 1, FDF 1, res 1, BRS 1                  17 bits
        + dynamic stuff bits before BRS: at most (16 - 1) // 4 = 3
    data phase, at the data bitrate:
        ESI 1, DLC 4, data 8n                                                    5 + 8n
        + the rest of the dynamic stuff bits (see below)
        stuff count 4 (3-bit Gray-coded count and parity)
        CRC 17 (n <= 16) or 21 (n > 16)
        fixed stuff bits: one before the stuff count and one after every 4 further
        bits of the CRC field: 6 with CRC-17, 7 with CRC-21
        CRC delimiter 1                                              33 + 8n with CRC-17
    back at the nominal bitrate:
        ACK slot 1, ACK delimiter 1, EOF 7, intermission (IFS) 3                  12 bits

The bitrate switches at the sample point of BRS and back at the sample point of the CRC
delimiter; counting BRS whole in the arbitration phase and the CRC delimiter whole in the
data phase gives exactly one nominal and one data bit time for the two, whatever the
sample points. Dynamic stuffing runs from SOF to the end of the data field (22 + 8n bits);
its worst case is (22 + 8n - 1) // 4 stuff bits (the classic bound, which may count one
stuff bit after the last data bit that the fixed stuff bit replaces: conservative by at most
one data bit). Of these at most 3 fall before BRS; the worst-case time puts the most
possible there (3) and the rest in the data phase. No stuff bits after the CRC delimiter.
So with CRC-17: 29 + (33 + 8n) bits nominal, 32 + (33 + 8n + (21 + 8n) // 4 - 3) worst;
for 8 bytes 29 + 97 and 32 + 115. Frames keep their classic payload sizes under FD (the
mapping fixes them); a size that is not an FD data length would be padded to the next one.
The ACK slot, which receivers accept two bits wide, is counted as the one bit sent.
"""

import math
from dataclasses import dataclass
from fractions import Fraction

from protocol import busload, contract, emcy, ids, objects, pdo, units

DEFAULT_LIMIT_PCT = 60.0
MAX_CLASSIC_BYTES = 8

# CAN FD (ISO 11898-1:2015), base format, 11-bit identifier
FD_DATA_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
FD_ARBITRATION_HEADER_BITS = 17  # SOF, identifier 11, RRS, IDE, FDF, res, BRS
FD_STUFFABLE_BEFORE_BRS = 16  # SOF .. res: stuff bits here are sent at the nominal bitrate
FD_CONTROL_DATA_PHASE_BITS = 5  # ESI, DLC 4
FD_STUFF_COUNT_BITS = 4  # 3-bit Gray code + parity
FD_CRC_DELIMITER_BITS = 1
FD_TAIL_NOMINAL_BITS = 12  # ACK slot, ACK delimiter, EOF 7, intermission 3

NMT_COMMAND_BYTES = 2  # CiA 301: command specifier, node id
SDO_BYTES = 8  # CiA 301: every SDO frame carries 8 bytes
HEARTBEAT_BYTES = 1  # CiA 301: NMT state


# -- per-frame bit counts ---------------------------------------------------------------


def classic_frame_bits(n_bytes):
    """(nominal, worst) bits of a classic 11-bit data frame, intermission included."""
    if not 0 <= n_bytes <= MAX_CLASSIC_BYTES:
        raise ValueError("classic CAN frames carry 0 to 8 data bytes")
    return busload.frame_bits_nominal(n_bytes), busload.frame_bits_worst_case(n_bytes)


def fd_data_length(n_bytes):
    """The smallest CAN FD data length that holds n_bytes (the payload is padded to it)."""
    for length in FD_DATA_LENGTHS:
        if length >= n_bytes:
            return length
    raise ValueError("CAN FD frames carry at most 64 data bytes")


def fd_crc_bits(n_bytes):
    """CRC-17 for up to 16 data bytes, CRC-21 above."""
    return 17 if fd_data_length(n_bytes) <= 16 else 21


def fd_fixed_stuff_bits(n_bytes):
    """One fixed stuff bit before the stuff count, then one after every 4 bits of the
    stuff count and CRC sequence (none after the last bit): 6 with CRC-17, 7 with CRC-21."""
    field = FD_STUFF_COUNT_BITS + fd_crc_bits(n_bytes)
    return 1 + (field - 1) // 4


@dataclass(frozen=True)
class FdFrameBits:
    """Bits of one CAN FD frame (BRS set), split by the bitrate they are sent at."""

    data_bytes: int  # the FD data length sent (payload padded to a valid FD length)
    arbitration_nominal: int
    arbitration_worst: int
    data_phase_nominal: int
    data_phase_worst: int

    @property
    def nominal(self):
        return self.arbitration_nominal + self.data_phase_nominal

    @property
    def worst(self):
        return self.arbitration_worst + self.data_phase_worst


def fd_frame_bits(n_bytes):
    """Bit counts of an 11-bit CAN FD data frame with bit-rate switch (module docstring)."""
    n = fd_data_length(n_bytes)
    dynamic_region = FD_ARBITRATION_HEADER_BITS + FD_CONTROL_DATA_PHASE_BITS + 8 * n
    dynamic_worst = (dynamic_region - 1) // 4
    arbitration_stuff = min(dynamic_worst, (FD_STUFFABLE_BEFORE_BRS - 1) // 4)
    arbitration = FD_ARBITRATION_HEADER_BITS + FD_TAIL_NOMINAL_BITS
    data_phase = (
        FD_CONTROL_DATA_PHASE_BITS
        + 8 * n
        + FD_STUFF_COUNT_BITS
        + fd_crc_bits(n)
        + fd_fixed_stuff_bits(n)
        + FD_CRC_DELIMITER_BITS
    )
    return FdFrameBits(
        data_bytes=n,
        arbitration_nominal=arbitration,
        arbitration_worst=arbitration + arbitration_stuff,
        data_phase_nominal=data_phase,
        data_phase_worst=data_phase + dynamic_worst - arbitration_stuff,
    )


# -- traffic of one cycle, from the spec --------------------------------------------------


def _default(index, subindex=0):
    e = objects.entry(index, subindex)
    if e is None:
        raise ValueError("the spec has no object 0x%04X.%d" % (index, subindex))
    return e.default


def tpdo_share_per_sync(comm_index, cycle_us):
    """(frames per cycle per drive, how it follows) of a TPDO from its communication
    parameters 0x18xx: transmission type (sub 2), inhibit time (sub 3, 100 us)."""
    ttype = _default(comm_index, 2)
    where = "0x%04X.2 = %d" % (comm_index, ttype)
    if 1 <= ttype <= 240:
        if ttype == 1:
            return Fraction(1), where + ": every SYNC"
        return Fraction(1, ttype), where + ": once every %d SYNCs" % ttype
    if ttype == 0:
        return Fraction(1), where + ": acyclic synchronous, at most every SYNC"
    if ttype in (252, 253):
        return Fraction(0), where + ": on remote request only"
    if ttype in (254, 255):
        inhibit_us = _default(comm_index, 3) * 100
        if inhibit_us <= 0:
            raise ValueError(where + ": event-driven with no inhibit time has no bound")
        return Fraction(cycle_us) / inhibit_us, where + ": event, at most 1 per inhibit time"
    raise ValueError(where + ": reserved transmission type")


def rpdo_share_per_sync(comm_index):
    ttype = _default(comm_index, 2)
    where = "0x%04X.2 = %d" % (comm_index, ttype)
    if 0 <= ttype <= 240:
        return Fraction(1), where + ": synchronous, the controller sends one per cycle"
    raise ValueError(where + ": only synchronous RPDOs are budgeted")


@dataclass(frozen=True)
class Traffic:
    """One frame type of the cycle: who sends it, how big, how often."""

    name: str
    cob_ids: tuple  # one per producer
    data_bytes: int  # classic payload, fixed by the mapping / CiA 301
    per_cycle_each: Fraction  # frames per cycle per producer
    origin: str  # where the rate comes from

    @property
    def frames_per_cycle(self):
        return self.per_cycle_each * len(self.cob_ids)


def cycle_traffic(cycle_us, sync_counter=None, heartbeat_ms=None, include_idle=True):
    """The frame types of one steady-state control cycle of cycle_us (a Fraction or int).

    sync_counter: None follows the contract's 0x1019 (contract.SYNC_COUNTER_OVERFLOW);
    heartbeat_ms: None follows 0x1017.
    include_idle: also list EMCY, SDO and NMT with zero frames per cycle.
    """
    cycle_us = Fraction(cycle_us)
    drives = ids.DRIVE_NODE_IDS
    nodes = tuple(drives) + (ids.CONTROLLER_NODE_ID,)
    if sync_counter is None:
        sync_counter = contract.SYNC_COUNTER_OVERFLOW > 0
    if heartbeat_ms is None:
        heartbeat_ms = _default(0x1017)
    traffic = [
        Traffic(
            "SYNC",
            (_default(0x1005) & 0x7FF,),  # bits 29..31 of 0x1005 are flags
            1 if sync_counter else 0,
            Fraction(1),
            "one per cycle" + (" with counter (0x1019)" if sync_counter else ", no counter"),
        )
    ]
    share, origin = rpdo_share_per_sync(pdo.RPDO1.comm_index)
    traffic.append(
        Traffic(
            "RPDO1", tuple(pdo.RPDO1.cob_id(n) for n in drives), pdo.RPDO1.length, share, origin
        )
    )
    for layout in (pdo.TPDO1, pdo.TPDO2):
        share, origin = tpdo_share_per_sync(layout.comm_index, cycle_us)
        traffic.append(
            Traffic(
                layout.name, tuple(layout.cob_id(n) for n in drives), layout.length, share, origin
            )
        )
    if heartbeat_ms > 0:
        hb_share = cycle_us / (heartbeat_ms * 1000)
        hb_origin = "every %d ms (0x1017), drives and controller" % heartbeat_ms
    else:
        hb_share = Fraction(0)
        hb_origin = "off (0x1017 = 0)"
    traffic.append(
        Traffic(
            "heartbeat",
            tuple(ids.heartbeat_id(n) for n in nodes),
            HEARTBEAT_BYTES,
            hb_share,
            hb_origin,
        )
    )
    if include_idle:
        zero = Fraction(0)
        traffic += [
            Traffic(
                "EMCY",
                tuple(ids.emcy_id(n) for n in nodes),
                emcy.EMCY_LENGTH,
                zero,
                "on a fault only: none in steady state",
            ),
            Traffic(
                "SDO rx",
                tuple(ids.sdo_rx_id(n) for n in drives),
                SDO_BYTES,
                zero,
                "configuration only: none in steady state",
            ),
            Traffic(
                "SDO tx",
                tuple(ids.sdo_tx_id(n) for n in drives),
                SDO_BYTES,
                zero,
                "configuration only: none in steady state",
            ),
            Traffic("NMT", (ids.NMT,), NMT_COMMAND_BYTES, zero, "boot only: none in steady state"),
        ]
    return traffic


# -- the budget ------------------------------------------------------------------------


def _f(x):
    return float(x)


@dataclass(frozen=True)
class FrameBudget:
    """One frame type's share of the cycle. Bits count both phases; times are on the bus."""

    name: str
    cob_ids: tuple
    data_bytes: int
    wire_data_bytes: int  # data bytes sent (FD: padded to an FD length; equal here)
    frames_per_cycle: Fraction
    arbitration_bits_nominal: int  # classic: all bits
    arbitration_bits_worst: int
    data_phase_bits_nominal: int  # classic: 0
    data_phase_bits_worst: int
    bitrate: int
    data_bitrate: int
    origin: str

    @property
    def bits_nominal(self):
        return self.arbitration_bits_nominal + self.data_phase_bits_nominal

    @property
    def bits_worst(self):
        return self.arbitration_bits_worst + self.data_phase_bits_worst

    def _time_us(self, arbitration, data_phase):
        return Fraction(arbitration * 10**6, self.bitrate) + Fraction(
            data_phase * 10**6, self.data_bitrate
        )

    @property
    def time_us_nominal(self):
        return self._time_us(self.arbitration_bits_nominal, self.data_phase_bits_nominal)

    @property
    def time_us_worst(self):
        return self._time_us(self.arbitration_bits_worst, self.data_phase_bits_worst)

    # this frame type's share of one cycle (frames per cycle x the per-frame figure)
    @property
    def bits_per_cycle_nominal(self):
        return self.frames_per_cycle * self.bits_nominal

    @property
    def bits_per_cycle_worst(self):
        return self.frames_per_cycle * self.bits_worst

    @property
    def time_us_per_cycle_nominal(self):
        return self.frames_per_cycle * self.time_us_nominal

    @property
    def time_us_per_cycle_worst(self):
        return self.frames_per_cycle * self.time_us_worst

    def as_dict(self):
        return {
            "name": self.name,
            "cob_ids": list(self.cob_ids),
            "data_bytes": self.data_bytes,
            "wire_data_bytes": self.wire_data_bytes,
            "frames_per_cycle": _f(self.frames_per_cycle),
            "origin": self.origin,
            "bits_nominal": self.bits_nominal,
            "bits_worst": self.bits_worst,
            "arbitration_bits_nominal": self.arbitration_bits_nominal,
            "arbitration_bits_worst": self.arbitration_bits_worst,
            "data_phase_bits_nominal": self.data_phase_bits_nominal,
            "data_phase_bits_worst": self.data_phase_bits_worst,
            "time_us_nominal": _f(self.time_us_nominal),
            "time_us_worst": _f(self.time_us_worst),
            "bits_per_cycle_nominal": _f(self.bits_per_cycle_nominal),
            "bits_per_cycle_worst": _f(self.bits_per_cycle_worst),
            "time_us_per_cycle_nominal": _f(self.time_us_per_cycle_nominal),
            "time_us_per_cycle_worst": _f(self.time_us_per_cycle_worst),
        }


@dataclass(frozen=True)
class BudgetResult:
    """The bus budget of one configuration. Loads in percent of bus time; `margin_pct` is
    limit minus worst-case load, in percentage points (negative: over the limit)."""

    rate_hz: Fraction
    bitrate: int
    fd: bool
    data_bitrate: int | None
    limit_pct: float
    sync_counter: bool
    heartbeat_ms: int
    frames: tuple

    @property
    def cycle_us(self):
        return Fraction(10**6) / self.rate_hz

    @property
    def frames_per_cycle(self):
        return sum((f.frames_per_cycle for f in self.frames), Fraction(0))

    @property
    def bits_per_cycle_nominal(self):
        return sum((f.bits_per_cycle_nominal for f in self.frames), Fraction(0))

    @property
    def bits_per_cycle_worst(self):
        return sum((f.bits_per_cycle_worst for f in self.frames), Fraction(0))

    @property
    def time_us_per_cycle_nominal(self):
        return sum((f.time_us_per_cycle_nominal for f in self.frames), Fraction(0))

    @property
    def time_us_per_cycle_worst(self):
        return sum((f.time_us_per_cycle_worst for f in self.frames), Fraction(0))

    def load_pct_of(self, time_us_per_cycle):
        """Exact load in percent of the cycle (a Fraction) of a bus time per cycle (us)."""
        return 100 * Fraction(time_us_per_cycle) / self.cycle_us

    def bits_time_us(self, bits):
        """Bus time of classic-CAN bits (a Fraction of us) at this budget's bitrate."""
        if self.fd:
            raise ValueError("a CAN FD frame's time depends on its phases, not its bit count")
        return Fraction(bits) * 10**6 / self.bitrate

    @property
    def load_pct_nominal(self):
        return _f(self.load_pct_of(self.time_us_per_cycle_nominal))

    @property
    def load_pct_worst(self):
        return _f(self.load_pct_of(self.time_us_per_cycle_worst))

    @property
    def margin_pct(self):
        return self.limit_pct - self.load_pct_worst

    @property
    def over_limit(self):
        return self.load_pct_worst > self.limit_pct

    def frame(self, name):
        for f in self.frames:
            if f.name == name:
                return f
        raise KeyError(name)

    def as_dict(self):
        return {
            "rate_hz": _f(self.rate_hz),
            "cycle_us": _f(self.cycle_us),
            "bitrate": self.bitrate,
            "fd": self.fd,
            "data_bitrate": self.data_bitrate,
            "limit_pct": self.limit_pct,
            "sync_counter": self.sync_counter,
            "heartbeat_ms": self.heartbeat_ms,
            "frames": [f.as_dict() for f in self.frames],
            "totals": {
                "frames_per_cycle": _f(self.frames_per_cycle),
                "bits_per_cycle_nominal": _f(self.bits_per_cycle_nominal),
                "bits_per_cycle_worst": _f(self.bits_per_cycle_worst),
                "time_us_per_cycle_nominal": _f(self.time_us_per_cycle_nominal),
                "time_us_per_cycle_worst": _f(self.time_us_per_cycle_worst),
            },
            "load_pct_nominal": self.load_pct_nominal,
            "load_pct_worst": self.load_pct_worst,
            "margin_pct": self.margin_pct,
            "over_limit": self.over_limit,
        }


def _positive_finite(value, what):
    if isinstance(value, bool) or not isinstance(value, int | float | Fraction):
        raise ValueError("%s must be a number" % what)
    if not math.isfinite(value) or value <= 0:
        raise ValueError("%s must be positive and finite, got %r" % (what, value))


def bus_budget(
    rate_hz=None,
    bitrate=units.DEFAULT_BITRATE,
    fd=False,
    data_bitrate=None,
    limit_pct=DEFAULT_LIMIT_PCT,
    sync_counter=None,
    heartbeat_ms=None,
    include_idle=True,
):
    """The bus budget at rate_hz control cycles per second (default: 1 / 0x1006, 500 Hz).

    Classic CAN at `bitrate`, or with fd=True CAN FD with bit-rate switch: arbitration at
    `bitrate`, data phase at `data_bitrate` (>= bitrate). Raises ValueError on nonsense.
    """
    if rate_hz is None:
        rate_hz = Fraction(10**6, _default(0x1006))
    _positive_finite(rate_hz, "rate")
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) or bitrate <= 0:
        raise ValueError("bitrate must be a positive integer, got %r" % (bitrate,))
    if fd:
        if data_bitrate is None:
            raise ValueError("CAN FD needs a data bitrate")
        if isinstance(data_bitrate, bool) or not isinstance(data_bitrate, int):
            raise ValueError("data bitrate must be an integer, got %r" % (data_bitrate,))
        if data_bitrate < bitrate:
            raise ValueError(
                "data bitrate %d is below the nominal bitrate %d" % (data_bitrate, bitrate)
            )
    elif data_bitrate is not None:
        raise ValueError("a data bitrate applies to CAN FD only")
    _positive_finite(limit_pct, "limit")
    if limit_pct > 100:
        raise ValueError("limit must be at most 100 %%, got %r" % (limit_pct,))
    if heartbeat_ms is not None and (
        isinstance(heartbeat_ms, bool) or not isinstance(heartbeat_ms, int) or heartbeat_ms < 0
    ):
        raise ValueError("heartbeat period must be a non-negative integer of ms")
    rate = Fraction(rate_hz)
    cycle_us = Fraction(10**6) / rate
    if sync_counter is None:
        sync_counter = contract.SYNC_COUNTER_OVERFLOW > 0
    if heartbeat_ms is None:
        heartbeat_ms = _default(0x1017)
    frames = []
    for t in cycle_traffic(cycle_us, sync_counter, heartbeat_ms, include_idle):
        if fd:
            b = fd_frame_bits(t.data_bytes)
            wire, arb_nom, arb_worst, dp_nom, dp_worst = (
                b.data_bytes,
                b.arbitration_nominal,
                b.arbitration_worst,
                b.data_phase_nominal,
                b.data_phase_worst,
            )
        else:
            nom, worst = classic_frame_bits(t.data_bytes)
            wire, arb_nom, arb_worst, dp_nom, dp_worst = t.data_bytes, nom, worst, 0, 0
        frames.append(
            FrameBudget(
                name=t.name,
                cob_ids=t.cob_ids,
                data_bytes=t.data_bytes,
                wire_data_bytes=wire,
                frames_per_cycle=t.frames_per_cycle,
                arbitration_bits_nominal=arb_nom,
                arbitration_bits_worst=arb_worst,
                data_phase_bits_nominal=dp_nom,
                data_phase_bits_worst=dp_worst,
                bitrate=bitrate,
                data_bitrate=data_bitrate if fd else bitrate,
                origin=t.origin,
            )
        )
    return BudgetResult(
        rate_hz=rate,
        bitrate=bitrate,
        fd=bool(fd),
        data_bitrate=data_bitrate if fd else None,
        limit_pct=float(limit_pct),
        sync_counter=bool(sync_counter),
        heartbeat_ms=heartbeat_ms,
        frames=tuple(frames),
    )


def exact_bits_per_cycle(result, payloads):
    """Bits per cycle of a classic-CAN budget when every frame of a type carries one content.

    payloads: frame type name -> data bytes, for every type sent in steady state (types with
    no frames per cycle are skipped). Each producer's frame is counted exactly
    (busload.frame_bits: the stuff bits its identifier and that content cause), at the
    budget's frames per cycle; the result lies between bits_per_cycle_nominal and
    bits_per_cycle_worst.
    """
    if result.fd:
        raise ValueError("exact bit counts are for classic CAN frames")
    total = Fraction(0)
    for f in result.frames:
        if not f.frames_per_cycle:
            continue
        data = bytes(payloads[f.name])
        if len(data) != f.data_bytes:
            raise ValueError("%s carries %d bytes, not %d" % (f.name, f.data_bytes, len(data)))
        each = f.frames_per_cycle / len(f.cob_ids)
        total += each * sum(busload.frame_bits(can_id, data) for can_id in f.cob_ids)
    return total


@dataclass(frozen=True)
class Verdict:
    ok: bool
    load_pct_worst: float
    limit_pct: float
    margin_pct: float
    message: str


def describe_bus(result):
    if result.fd:
        return "CAN FD %s/%s kbit/s" % (
            _fmt_num(result.bitrate / 1000),
            _fmt_num(result.data_bitrate / 1000),
        )
    return "classic CAN %s kbit/s" % _fmt_num(result.bitrate / 1000)


def check(result, limit_pct=None):
    """Whether the worst-case load stays within limit_pct (default: the result's limit).

    Equal to the limit passes; above it is refused, with a one-line reason."""
    limit = result.limit_pct if limit_pct is None else float(limit_pct)
    worst = result.load_pct_worst
    margin = limit - worst
    where = "%s Hz on %s" % (_fmt_num(_f(result.rate_hz)), describe_bus(result))
    if worst > limit:
        message = (
            "worst-case bus load %.1f %% exceeds the %s %% limit at %s (over by %.1f points)"
            % (worst, _fmt_num(limit), where, -margin)
        )
        return Verdict(False, worst, limit, margin, message)
    message = "worst-case bus load %.1f %% within the %s %% limit at %s (margin %.1f points)" % (
        worst,
        _fmt_num(limit),
        where,
        margin,
    )
    return Verdict(True, worst, limit, margin, message)


def _fmt_num(x):
    return ("%.3f" % x).rstrip("0").rstrip(".")
