"""The firmware's 32-bit microsecond timebase: wrapping time stamps and their differences.

An MCU's free-running microsecond timer is 32 bits wide and wraps after 2^32 us (71.6 min);
a signed int32 of microseconds overflows after 2^31 us (35.8 min). So the firmware never
compares two time stamps directly: a stamp is the timer's 32 bits read as a signed int32
(`ticks_us`), a later instant is `ticks_add(t, delta_us)`, and two instants are compared
only through `ticks_diff(a, b)`, a - b modulo 2^32 taken as signed. That difference is right
while the two instants lie less than 2^31 us (35.8 min) apart, which is why intervals that
may grow without bound (the age of a drive's last heartbeat) are accumulated cycle by cycle
and saturated, not computed from a stamp that may be hours old.

The names follow MicroPython's time.ticks_us / ticks_add / ticks_diff (whose period is
2^30 on small-int ports; ours is the MCU timer's 2^32, stated here once). Every value
returned fits int32; intermediates of `ticks_add` and `ticks_diff` may reach 2^33 (a
big-int allocation on a 32-bit MicroPython port, not a different result).

Units: integer microseconds.
"""

TICKS_PERIOD_US = 1 << 32  # the timer's period: 2^32 us, 71.6 min
_HALF = 1 << 31
_MASK = 0xFFFFFFFF


def ticks_us(now_us):
    """The timer's reading at host time now_us (any integer): its low 32 bits as int32."""
    return ((now_us + _HALF) & _MASK) - _HALF


def ticks_add(t_us, delta_us):
    """The stamp delta_us after stamp t_us (delta within +-2^31 us), wrapped."""
    return ((t_us + delta_us + _HALF) & _MASK) - _HALF


def ticks_diff(a_us, b_us):
    """a - b in us, modulo 2^32 as a signed int32: positive when a is after b (exact while
    the two lie less than 2^31 us apart)."""
    return ((a_us - b_us + _HALF) & _MASK) - _HALF
