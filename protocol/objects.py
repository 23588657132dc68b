"""The object dictionary of the emulated drive, and the PDO mapping it implies: the spec.

One entry per (index, subindex): name, CANopen data type, access, PDO-mappability, unit,
scale (physical value = raw * scale_num / scale_den, in `unit`), range and default. Every
other view of the contract is derived from this table: the drives' object dictionaries and
SDO server, the PDO codecs (protocol/pdo.py), the DBC, the EDS and docs/protocol.md.

A `node_relative` default is "plus the node id" (EDS: $NODEID+...), as for COB-IDs.
Plain tuples and a small class so that MicroPython can import it.

Writes: every writable object is a parameter that the controller sets at boot, and every one
of them matters to safety (limits, reactions, timing, PDO layout), so the drive accepts SDO
downloads in PRE-OPERATIONAL only (`WRITE_RULE`); in OPERATIONAL a download is refused with
0x08000022 (device state), reads stay allowed; in STOPPED there is no SDO at all. A value
outside [minimum, maximum] is refused with 0x06090031 (too high) or 0x06090032 (too low), a
value inside the range that the drive does not implement (`values`, or a rule the drive
checks, e.g. a COB-ID it cannot use) with 0x06090030. The controlword and the target torque
come by RPDO only. The ranges are the EDS's LowLimit/HighLimit and the protocol document's.
"""

from protocol import cia402, contract, ids, units
from protocol.pdo import RPDO1_MAP, TPDO1_MAP, TPDO2_EVERY_N_SYNC, TPDO2_MAP

# CANopen data types (CiA 301 table 44): code, bits, signed, struct format
BOOLEAN = 0x0001
INTEGER8 = 0x0002
INTEGER16 = 0x0003
INTEGER32 = 0x0004
UNSIGNED8 = 0x0005
UNSIGNED16 = 0x0006
UNSIGNED32 = 0x0007

TYPE_INFO = {
    BOOLEAN: ("BOOLEAN", 8, False, "B"),
    INTEGER8: ("INTEGER8", 8, True, "b"),
    INTEGER16: ("INTEGER16", 16, True, "h"),
    INTEGER32: ("INTEGER32", 32, True, "i"),
    UNSIGNED8: ("UNSIGNED8", 8, False, "B"),
    UNSIGNED16: ("UNSIGNED16", 16, False, "H"),
    UNSIGNED32: ("UNSIGNED32", 32, False, "I"),
}

RO = "ro"
RW = "rw"
WO = "wo"
CONST = "const"


def type_range(data_type):
    _name, bits, signed, _fmt = TYPE_INFO[data_type]
    if data_type == BOOLEAN:
        return 0, 1
    if signed:
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return 0, (1 << bits) - 1


class Entry:
    __slots__ = (
        "index",
        "subindex",
        "name",
        "data_type",
        "access",
        "pdo",
        "unit",
        "scale_num",
        "scale_den",
        "minimum",
        "maximum",
        "default",
        "description",
        "node_relative",
        "values",
    )

    def __init__(
        self,
        index,
        subindex,
        name,
        data_type,
        access,
        default=0,
        unit="",
        scale=(1, 1),
        minimum=None,
        maximum=None,
        pdo=False,
        description="",
        node_relative=False,
        values=None,
    ):
        lo, hi = type_range(data_type)
        self.index = index
        self.subindex = subindex
        self.name = name
        self.data_type = data_type
        self.access = access
        self.pdo = pdo
        self.unit = unit
        self.scale_num = scale[0]
        self.scale_den = scale[1]
        self.minimum = lo if minimum is None else minimum
        self.maximum = hi if maximum is None else maximum
        self.default = default
        self.description = description
        self.node_relative = node_relative
        self.values = values  # None, or the only values the drive implements in the range

    @property
    def bits(self):
        return TYPE_INFO[self.data_type][1]

    @property
    def size(self):
        return TYPE_INFO[self.data_type][1] // 8

    def default_for(self, node_id):
        if self.node_relative:
            return self.default + node_id
        return self.default


def _mapping(index, subindex, bits):
    return (index << 16) | (subindex << 8) | bits


PDO_TRANSMISSION_SYNC = 1  # 1..240: on every n-th SYNC
PDO_TRANSMISSION_EVENT = 0xFF  # manufacturer event / event timer


def _pdo_comm(index, name, cob_id, transmission_type, event_timer_ms, is_rpdo):
    entries = [
        Entry(index, 0, name + " highest sub-index", UNSIGNED8, CONST, 5),
        Entry(
            index,
            1,
            name + " COB-ID",
            UNSIGNED32,
            RW,
            cob_id,
            maximum=COB_ID_INVALID | 0x7FF,
            description="bits 0-10 the 11-bit identifier, bit 31 set: PDO not valid; a valid "
            "PDO's identifier changes only through not valid (CiA 301); reserved identifiers "
            "(NMT, SYNC, heartbeat, SDO, LSS ranges) are refused",
            node_relative=True,
        ),
    ]
    if is_rpdo:
        entries.append(
            Entry(
                index,
                2,
                name + " transmission type",
                UNSIGNED8,
                RW,
                transmission_type,
                maximum=240,
                description="0..240: synchronous, applied at the next SYNC (the only kind)",
            )
        )
        entries.append(
            Entry(
                index,
                5,
                name + " event timer",
                UNSIGNED16,
                RW,
                event_timer_ms,
                "ms",
                minimum=1,
                maximum=RPDO_DEADLINE_MAX_MS,
                description="RPDO deadline: no RPDO for longer is a communication error "
                "(0x6007); it cannot be switched off",
            )
        )
        return entries
    entries += [
        Entry(
            index,
            2,
            name + " transmission type",
            UNSIGNED8,
            RW,
            transmission_type,
            minimum=1,
            maximum=240,
            description="1..240: sent on every n-th SYNC (the only kind)",
        ),
        Entry(
            index,
            3,
            name + " inhibit time",
            UNSIGNED16,
            RW,
            0,
            "us",
            (100, 1),
            maximum=0,
            description="0: synchronous TPDOs have no inhibit time",
        ),
        Entry(
            index,
            5,
            name + " event timer",
            UNSIGNED16,
            RW,
            0,
            "ms",
            maximum=0,
            description="0: synchronous TPDOs have no event timer",
        ),
    ]
    return entries


def _pdo_map(index, name, mapping):
    entries = [Entry(index, 0, name + " number of mapped objects", UNSIGNED8, RO, len(mapping))]
    for i, (obj, sub, bits) in enumerate(mapping):
        entries.append(
            Entry(
                index,
                i + 1,
                name + " mapped object %d" % (i + 1),
                UNSIGNED32,
                RO,
                _mapping(obj, sub, bits),
            )
        )
    return entries


COB_ID_INVALID = 0x80000000

RATED_CURRENT_MA = 1740
# Peak torque and current: 3 x rated, the power stage's peak rating (3 x 1.74 A = 5.22 A,
# hostsim/plant/params.py PowerStageParams); 0x6072 and 0x6073 cannot be set above it
MAX_TORQUE_PERMILLE = 3000
MAX_CURRENT_PERMILLE = 3000

# Timing parameters (ranges of 0x1006, 0x1017, 0x1400:5). The communication cycle 0x1006 is
# 500 us (2 kHz: classic CAN at 1 Mbit/s cannot carry four drives' PDOs faster, DESIGN.md
# section 4) to 100 ms (10 Hz: slower is no control loop for a trunk; SYNC loss is then
# found after 3 x 100 ms); 0 (no SYNC monitoring) is refused.
CYCLE_MIN_US = 500
CYCLE_MAX_US = 100000
# The producer heartbeat 0x1017: 10 ms (four drives then load 1 Mbit/s by 2.6 %) to 1 s (a
# consumer notices the loss after 2.5 s, longer than any hazard of docs/safety.md may take),
# or 0: no heartbeat (CiA 301; an integrator who turns heartbeats off relies on the TPDO1 and
# RPDO deadlines alone, which find a lost node within cycles, not periods).
HEARTBEAT_MIN_MS = 10
HEARTBEAT_MAX_MS = 1000
# The RPDO deadline 0x1400:5: 5 cycles of the slowest cycle
RPDO_DEADLINE_MAX_MS = 500

# Rod force limit 0x2011: at most 3000 N, about what the screw makes at the motor's stall
# torque (2 pi x 0.9 x 1.05 N m / 2 mm = 2969 N): a higher limit could never trip. Load cell
# tare 0x2012: +-100 N, far beyond any zero error (the emulation's bias has sd 2 N) and well
# below the 800 N default limit, so a tare cannot hide a force near the limit.
ROD_FORCE_LIMIT_MIN_DN = 100
ROD_FORCE_LIMIT_MAX_DN = 30000
LOAD_CELL_TARE_MAX_DN = 1000

# -- quick stop and software position limits (0x6085, 0x607D) ------------------------------
# 1 inc = 125/1024 um. Quick stop deceleration 0x6085: 1 m/s^2 at the rod,
# 1e6 um/s^2 x 1024/125 = 8192000 inc/s^2. Range 1..2 m/s^2. Below 1 m/s^2 (0 never
# decelerates) an unloaded rod that runs away from mid-stroke gains speed faster than the
# checks below can allow for (up to 26 mm/s per 1 ms check at 5.22 A on the rotor alone):
# measured at 0.5 m/s^2 it reached the mechanical end (335.04 mm), at 1 m/s^2 it stopped
# at 326.8 mm (tests/hostsim/test_drive_safety.py). The power stage's 5.22 A cannot
# follow much more than 1.2 m/s^2 with the trunk's equivalent mass on a rod (535 kg
# reflected: 3.47e-6 + 535 x (2 mm / 2 pi)^2 = 5.8e-5 kg m^2, 0.28 N m / 5.8e-5 kg m^2
# = 4850 rad/s^2 = 1.5 m/s^2 less the load; measured 1.17 m/s^2 with 1.5 asked), so a
# faster ramp makes the estimate below too short: up to 2 m/s^2 its reaction allowance
# still covered that (a loaded runaway stopped at 331.8 mm), above it is refused.
QUICK_STOP_DECEL_INC_S2 = 8192000
QUICK_STOP_DECEL_MIN_INC_S2 = 8192000
QUICK_STOP_DECEL_MAX_INC_S2 = 16384000
# Full rod speed: the motor's maximum permissible speed, 12000 rpm x 2 mm/rev = 400 mm/s
# (the no-load speed at 48 V is lower, 178 rpm/V x 48 V = 8544 rpm = 285 mm/s; a load
# that back-drives the rod can push it faster).
MAX_ROD_SPEED_UM_S = 400000
# Stopping distance from full speed at 0x6085: v^2 / 2a = 0.4^2 / (2 x 1) m = 80 mm, plus
# the reaction time below at full speed, 0.4 m/s x 25 ms = 10 mm: 90 mm. Static limits
# 90 mm inside each end would leave 255..245 mm, no stroke at all; even at the controller's
# own speed limit (100 mm/s) they would cost 5 + 2.5 mm at each end, beyond the lumbar
# norms' 171 mm. So the drive's position check is braking-distance aware: at every check
# (each SYNC and every DriveConfig.limit_check_us) it faults POSITION_LIMIT when the rod
# is outside 0x607D or when the point where a quick stop from its present speed v would
# end, x + v|v| / (2 x 0x6085) + v x POSITION_REACTION_US, lies outside 0x607D. The rod
# then stops inside the limits at any speed the quick stop can brake from, and the
# limits themselves need only the margin of what that estimate leaves out: 1 mm inside
# the mechanical ends (165 / 335 mm), between them and the controller's hard stroke
# (167 / 333 mm), so that the controller's supervisor acts first.
# POSITION_REACTION_US: one check period (1 ms) plus the lag of the drive's braking speed
# loop behind its ramp, J / (Km x gain) = 5.8e-5 / (53.8e-3 x 0.05) = 21.5 ms with the
# trunk's equivalent mass (hostsim/plant/params.py), rounded up to 25 ms.
POSITION_REACTION_US = 25000
POSITION_LIMIT_MARGIN_UM = 1000
POSITION_LIMIT_MIN_INC = units.rod_length_um_to_inc(
    units.ROD_MIN_LENGTH_UM + POSITION_LIMIT_MARGIN_UM
)
POSITION_LIMIT_MAX_INC = units.rod_length_um_to_inc(
    units.ROD_MAX_LENGTH_UM - POSITION_LIMIT_MARGIN_UM
)
STROKE_INC = units.rod_length_um_to_inc(units.ROD_MAX_LENGTH_UM)

# Quick stop option codes the drive implements (0x605A): disable drive, quick stop ramp
# (0x6085) then disable, quick stop ramp and stay; fault reaction (0x605E): torque off,
# quick stop ramp. The others (slow-down ramp, current or voltage limit) would need
# objects this drive does not have, and are refused rather than run as something else.
QUICK_STOP_OPTIONS = (
    cia402.QUICK_STOP_DISABLE_DRIVE,
    cia402.QUICK_STOP_RAMP_THEN_DISABLE,
    cia402.QUICK_STOP_RAMP_STAY,
)
FAULT_REACTION_OPTIONS = (
    cia402.FAULT_REACTION_DISABLE_DRIVE,
    cia402.FAULT_REACTION_QUICK_STOP_RAMP,
)

WRITE_RULE = (
    "SDO downloads are accepted in PRE-OPERATIONAL only (0x08000022 in OPERATIONAL) and "
    "within each object's range (0x06090031 too high, 0x06090032 too low, 0x06090030 a value "
    "the drive does not implement)"
)

# A table reads better one entry per line than one argument per line:
# fmt: off
ENTRIES = tuple(
    [
        Entry(0x1000, 0, "Device type", UNSIGNED32, RO, contract.DEVICE_TYPE_CIA402_SERVO,
              description="CiA 402, servo drive"),
        Entry(0x1001, 0, "Error register", UNSIGNED8, RO, 0, pdo=True),
        Entry(0x1005, 0, "COB-ID SYNC", UNSIGNED32, RW, ids.SYNC, minimum=1, maximum=0x7FF,
              description="the 11-bit identifier; the drive consumes SYNC, never produces it "
                          "(bit 30 refused)"),
        Entry(0x1006, 0, "Communication cycle period", UNSIGNED32, RW, units.DEFAULT_CYCLE_US,
              "us", minimum=CYCLE_MIN_US, maximum=CYCLE_MAX_US,
              description="SYNC period; no SYNC for 3 periods is SYNC loss (0x6007)"),
        Entry(0x1014, 0, "COB-ID EMCY", UNSIGNED32, RW, ids.EMCY_BASE, node_relative=True,
              minimum=1, maximum=0x7FF,
              description="the 11-bit identifier of the drive's EMCY; it cannot be disabled"),
        Entry(0x1016, 0, "Consumer heartbeat time highest sub-index", UNSIGNED8, CONST, 1),
        Entry(0x1016, 1, "Consumer heartbeat time", UNSIGNED32, RW, 0, maximum=0x007FFFFF,
              description="bits 16-23 node id of the producer (the controller, 1..127, not "
                          "the drive), bits 0-15 time in ms; 0 = off"),
        Entry(0x1017, 0, "Producer heartbeat time", UNSIGNED16, RW, contract.HEARTBEAT_PERIOD_MS,
              "ms", minimum=0, maximum=HEARTBEAT_MAX_MS,
              values=(0,) + tuple(range(HEARTBEAT_MIN_MS, HEARTBEAT_MAX_MS + 1))),
        Entry(0x1018, 0, "Identity highest sub-index", UNSIGNED8, CONST, 4),
        Entry(0x1018, 1, "Vendor-ID", UNSIGNED32, RO, contract.EMULATED_DRIVE_IDENTITY[0]),
        Entry(0x1018, 2, "Product code", UNSIGNED32, RO, contract.EMULATED_DRIVE_IDENTITY[1]),
        Entry(0x1018, 3, "Revision number", UNSIGNED32, RO, 0x00010000),
        Entry(0x1018, 4, "Serial number", UNSIGNED32, RO, 0),
        Entry(0x1019, 0, "Synchronous counter overflow value", UNSIGNED8, RW, 0, maximum=240,
              values=(0,) + tuple(range(2, 241)),
              description="0: SYNC without counter; 2..240: SYNC with a counter byte; a SYNC "
                          "of the other length is ignored (1 is refused)"),
    ]
    # RPDO1 deadline: the one the controller sets at boot for the default cycle
    + _pdo_comm(0x1400, "RPDO1", ids.RPDO1_BASE, 1,
                contract.rpdo_deadline_ms(units.DEFAULT_CYCLE_US), True)
    + _pdo_map(0x1600, "RPDO1 mapping", RPDO1_MAP)
    + _pdo_comm(0x1800, "TPDO1", ids.TPDO1_BASE, 1, 0, False)
    + _pdo_comm(0x1801, "TPDO2", ids.TPDO2_BASE, TPDO2_EVERY_N_SYNC, 0, False)
    + _pdo_map(0x1A00, "TPDO1 mapping", TPDO1_MAP)
    + _pdo_map(0x1A01, "TPDO2 mapping", TPDO2_MAP)
    + [
        Entry(0x2010, 0, "Rod force", INTEGER16, RO, 0, "N", (1, 10), pdo=True,
              description="load cell, compression positive"),
        Entry(0x2011, 0, "Rod force limit", UNSIGNED16, RW, 8000, "N", (1, 10),
              minimum=ROD_FORCE_LIMIT_MIN_DN, maximum=ROD_FORCE_LIMIT_MAX_DN,
              description="the drive's own limit on the rod force: beyond it, fault 0xFF10"),
        Entry(0x2012, 0, "Load cell offset", INTEGER16, RW, 0, "N", (1, 10),
              minimum=-LOAD_CELL_TARE_MAX_DN, maximum=LOAD_CELL_TARE_MAX_DN,
              description="subtracted from the load cell reading"),
        Entry(0x603F, 0, "Error code", UNSIGNED16, RO, 0, pdo=True,
              description="last EMCY code of the drive"),
        Entry(0x6007, 0, "Abort connection option code", INTEGER16, RW, cia402.ABORT_QUICK_STOP,
              minimum=1, maximum=3,
              description="reaction to RPDO deadline, SYNC or heartbeat loss and to leaving "
                          "NMT OPERATIONAL while enabled: 1 fault, 2 disable voltage, "
                          "3 quick stop (0, no reaction, is refused)"),
        Entry(0x6040, 0, "Controlword", UNSIGNED16, RW, 0, pdo=True,
              description="by RPDO only (SDO download refused)"),
        Entry(0x6041, 0, "Statusword", UNSIGNED16, RO, 0, pdo=True),
        Entry(0x605A, 0, "Quick stop option code", INTEGER16, RW,
              cia402.QUICK_STOP_RAMP_STAY, minimum=0, maximum=6,
              values=QUICK_STOP_OPTIONS,
              description="0 disable drive; 2 brake along 0x6085, then SWITCH ON DISABLED; "
                          "6 brake along 0x6085 and stay in QUICK STOP ACTIVE (1, 3, 4, 5 "
                          "refused)"),
        Entry(0x605D, 0, "Halt option code", INTEGER16, RW, 1, minimum=1, maximum=1,
              description="1: halt (controlword bit 8) brakes along 0x6085 and holds, "
                          "staying in OPERATION ENABLED"),
        Entry(0x605E, 0, "Fault reaction option code", INTEGER16, RW,
              cia402.FAULT_REACTION_QUICK_STOP_RAMP, minimum=0, maximum=2,
              values=FAULT_REACTION_OPTIONS,
              description="0 torque off at once; 2 brake along 0x6085; then FAULT (1 "
                          "refused)"),
        Entry(0x6060, 0, "Modes of operation", INTEGER8, RW, cia402.MODE_CYCLIC_SYNC_TORQUE,
              minimum=cia402.MODE_CYCLIC_SYNC_TORQUE, maximum=cia402.MODE_CYCLIC_SYNC_TORQUE,
              description="10: cyclic synchronous torque (the only mode)"),
        Entry(0x6061, 0, "Modes of operation display", INTEGER8, RO,
              cia402.MODE_CYCLIC_SYNC_TORQUE),
        Entry(0x6064, 0, "Position actual value", INTEGER32, RO, 0, "inc", pdo=True,
              description="0 at the retracted end of the stroke; 1 inc = 125/1024 um"),
        Entry(0x606C, 0, "Velocity actual value", INTEGER32, RO, 0, "inc/s", pdo=True),
        Entry(0x6071, 0, "Target torque", INTEGER16, RW, 0, "per mille of 0x6076", pdo=True,
              description="by RPDO only (SDO download refused)"),
        Entry(0x6072, 0, "Max torque", UNSIGNED16, RW, MAX_TORQUE_PERMILLE, "per mille of 0x6076",
              maximum=MAX_TORQUE_PERMILLE),
        Entry(0x6073, 0, "Max current", UNSIGNED16, RW, MAX_CURRENT_PERMILLE, "per mille of 0x6075",
              maximum=MAX_CURRENT_PERMILLE),
        Entry(0x6075, 0, "Motor rated current", UNSIGNED32, RO, RATED_CURRENT_MA, "mA"),
        Entry(0x6076, 0, "Motor rated torque", UNSIGNED32, RO, units.RATED_TORQUE_MNM, "mNm"),
        Entry(0x6077, 0, "Torque actual value", INTEGER16, RO, 0, "per mille of 0x6076", pdo=True),
        Entry(0x6078, 0, "Current actual value", INTEGER16, RO, 0, "per mille of 0x6075", pdo=True),
        Entry(0x6079, 0, "DC link circuit voltage", UNSIGNED32, RO, 48000, "mV"),
        Entry(0x607D, 0, "Software position limit highest sub-index", UNSIGNED8, CONST, 2),
        Entry(0x607D, 1, "Min position limit", INTEGER32, RW, POSITION_LIMIT_MIN_INC, "inc",
              minimum=0, maximum=STROKE_INC,
              description="rod length %d mm; the rod, and where a quick stop from its speed "
                          "would end, stay above it (else fault 0xFF11); below 0x607D:2"
                          % ((units.ROD_MIN_LENGTH_UM + POSITION_LIMIT_MARGIN_UM) // 1000)),
        Entry(0x607D, 2, "Max position limit", INTEGER32, RW, POSITION_LIMIT_MAX_INC, "inc",
              minimum=0, maximum=STROKE_INC,
              description="rod length %d mm; likewise from below; above 0x607D:1"
                          % ((units.ROD_MAX_LENGTH_UM - POSITION_LIMIT_MARGIN_UM) // 1000)),
        Entry(0x6085, 0, "Quick stop deceleration", UNSIGNED32, RW, QUICK_STOP_DECEL_INC_S2,
              "inc/s^2", minimum=QUICK_STOP_DECEL_MIN_INC_S2,
              maximum=QUICK_STOP_DECEL_MAX_INC_S2,
              description="1 m/s^2 at the rod (1..2 m/s^2)"),
        Entry(0x608F, 0, "Position encoder resolution highest sub-index", UNSIGNED8, CONST, 2),
        Entry(0x608F, 1, "Encoder increments", UNSIGNED32, RO, units.INC_PER_REV, "inc"),
        Entry(0x608F, 2, "Motor revolutions", UNSIGNED32, RO, 1, "rev"),
        Entry(0x6092, 0, "Feed constant highest sub-index", UNSIGNED8, CONST, 2),
        Entry(0x6092, 1, "Feed", UNSIGNED32, RO, units.SCREW_LEAD_UM, "um"),
        Entry(0x6092, 2, "Shaft revolutions", UNSIGNED32, RO, 1, "rev"),
        Entry(0x6502, 0, "Supported drive modes", UNSIGNED32, RO, contract.CST_SUPPORTED_BIT,
              description="bit 9: cyclic synchronous torque"),
    ]
)
# fmt: on

_BY_KEY = {}
for _e in ENTRIES:
    _BY_KEY[(_e.index, _e.subindex)] = _e


def entry(index, subindex=0):
    """The spec entry at (index, subindex), or None."""
    return _BY_KEY.get((index, subindex))


def has_index(index):
    for e in ENTRIES:
        if e.index == index:
            return True
    return False


def mapped_entries(layout):
    """The spec's entries of a protocol.pdo layout's mapped objects, in frame order."""
    return tuple(entry(index, subindex) for index, subindex, _bits in layout.mapping)
