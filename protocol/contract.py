"""What the controller asks of every drive at boot, and the timing both sides agree on.

Protocol core (MicroPython imports it; no dependencies): the firmware's CANopen master
runs this SDO set-up list, the generators quote it in the EDS notes and the protocol
document, and the drives' object dictionary defaults agree with it. It deliberately does not
import protocol/objects.py, so that a controller reading one default does not load the whole
object dictionary (heap on an MCU): each step carries the size of its value on the wire.

A set-up step is (index, subindex, value, mask, size_bytes): mask 0 downloads `value` (an
unsigned little-endian integer of `size_bytes`; signed values are given in two's
complement), a non-zero mask uploads the entry and requires (read & mask) == value.

Times: milliseconds where CANopen objects are in ms (heartbeat, RPDO deadline), integer
microseconds elsewhere.
"""

from protocol import cia402

# 0x1000 device type: CiA 402 drive (profile 402 = 0x0192) of type servo (0x0002 in the
# additional information); 0x6502 bit 9: cyclic synchronous torque supported
DEVICE_TYPE_CIA402_SERVO = 0x00020192
CST_SUPPORTED_BIT = 0x00000200

# Identity 0x1018 of the emulated drive: (vendor-ID, product code). The emulation has no
# CiA-assigned vendor-ID, so it carries 0 (unassigned); its product code reads "E5 0402",
# an exoskeleton CiA 402 drive. The controller checks the identity it is given (sdo_setup's
# `identity`, this one by default) and refuses any other drive.
EMULATED_DRIVE_IDENTITY = (0x00000000, 0x00E50402)

# Producer heartbeat 0x1017 of the drives, and the controller's own by default (ms)
HEARTBEAT_PERIOD_MS = 100
# A consumer declares a producer lost after 2.5 of its periods (CiA 301 leaves the
# ratio to the integrator; 2.5 tolerates one lost heartbeat and the jitter of the next)
CONSUMER_SLACK_NUM = 5
CONSUMER_SLACK_DEN = 2
# A drive that sees no RPDO1 for this many cycles takes the abort-connection reaction
RPDO_DEADLINE_CYCLES = 5
# The controller waits this long for an SDO response before failing the configuration
SDO_TIMEOUT_US = 50000
# The controller starts its control step when all TPDO1 are in, at the latest this long
# after its SYNC (TPDO1 missing then are stale for that cycle)
TPDO1_DEADLINE_US = 1500
# SYNC carries the CiA 301 counter (0x1019, on the controller and every drive): 1..240,
# then 1 again. Each drive echoes the low two bits of the counter of the SYNC its TPDO1
# sample belongs to in the statusword's manufacturer-specific bits 14-15
# (cia402.SW_SYNC_ECHO_*), so the controller can tell a late TPDO1 from this cycle's: a
# TPDO1 delayed by k cycles echoes a counter k behind. k = 4, 8 ... alias, but such a delay
# leaves at least 4 cycles without TPDO1 when it starts, which the stale check (3) finds.
# 240 is a multiple of 4, so the two bits count on across the wrap.
SYNC_COUNTER_OVERFLOW = 240


def consumer_time_ms(producer_ms):
    """Heartbeat consumer time for a producer period (ms), rounded down."""
    return producer_ms * CONSUMER_SLACK_NUM // CONSUMER_SLACK_DEN


def rpdo_deadline_ms(cycle_us):
    """RPDO1 event timer (0x1400:5) for a control cycle: RPDO_DEADLINE_CYCLES cycles, ms."""
    return cycle_us * RPDO_DEADLINE_CYCLES // 1000


def _u16(value):
    return value & 0xFFFF


def sdo_setup(
    controller_node_id,
    heartbeat_ms,
    cycle_us,
    max_torque_permille,
    identity=EMULATED_DRIVE_IDENTITY,
    sync_counter_overflow=SYNC_COUNTER_OVERFLOW,
):
    """The set-up steps the controller runs on every drive, in order.

    First the checks: device type (CiA 402 servo), identity 0x1018 (vendor-ID and product
    code equal to `identity`, a (vendor_id, product_code) pair: the emulated drive's by
    default; give another vendor's to run the controller with its drive), cyclic
    synchronous torque supported. Then the writes: the mode; the drives' heartbeat is the
    controller's; they watch the controller's heartbeat with `consumer_time_ms`; the
    communication cycle 0x1006 is `cycle_us` (the drives' SYNC loss check counts in it);
    RPDO deadline `rpdo_deadline_ms(cycle_us)`; a lost connection and a quick stop both
    brake along 0x6085 and then hold in QUICK STOP ACTIVE (0x605A = 6): the device holds a
    person's trunk, and a drive that lost its controller must not drop it; the torque goes
    off on the controller's disable voltage once the rod is at rest (firmware/supervisor.py,
    category 1), or through a fault. The drive's own torque limit is the controller's.
    The SYNC counter overflow 0x1019 is the controller's (`sync_counter_overflow`, 0: SYNC
    without a counter), so that the drives accept its SYNC and echo the counter.
    """
    vendor_id, product_code = identity
    return (
        (0x1000, 0, DEVICE_TYPE_CIA402_SERVO, 0xFFFFFFFF, 4),
        (0x1018, 1, vendor_id, 0xFFFFFFFF, 4),
        (0x1018, 2, product_code, 0xFFFFFFFF, 4),
        (0x6502, 0, CST_SUPPORTED_BIT, CST_SUPPORTED_BIT, 4),
        (0x6060, 0, cia402.MODE_CYCLIC_SYNC_TORQUE, 0, 1),
        (0x1006, 0, cycle_us, 0, 4),
        (0x1019, 0, sync_counter_overflow, 0, 1),
        (0x1017, 0, heartbeat_ms, 0, 2),
        (0x1016, 1, (controller_node_id << 16) | consumer_time_ms(heartbeat_ms), 0, 4),
        (0x1400, 5, rpdo_deadline_ms(cycle_us), 0, 2),
        (0x6007, 0, _u16(cia402.ABORT_QUICK_STOP), 0, 2),
        (0x605A, 0, _u16(cia402.QUICK_STOP_RAMP_STAY), 0, 2),
        (0x6072, 0, max_torque_permille, 0, 2),
    )


def setup_value(steps, index, subindex):
    """The value a set-up list downloads to (index, subindex), or None."""
    for i, s, value, mask, _size in steps:
        if i == index and s == subindex and not mask:
            return value
    return None
