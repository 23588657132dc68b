"""The lockstep bus against python-can's `virtual` interface on the same four-drive cycle.

One cycle among five parties (controller, four drives): the controller sends SYNC, each
drive answers with its TPDO1, the controller sends four RPDO1; every frame reaches the
four other parties' inboxes. The lockstep bus (hostsim/bus.py) also arbitrates and times
every frame to its exact bit count; python-can's virtual bus (in-process queues, no
network) copies each message to the other parties, which read their queues empty. Frames
are built once, outside the timing. Repeats alternate the two, and the ratio
(`bus_vs_python_can_virtual`: virtual time / lockstep time) is taken within each repeat.
"""

import time

from hostsim.bench import benchmark
from hostsim.bench.stats import summary
from protocol import ids, pdo
from protocol.frame import Frame

N_PARTIES = 5


def _frames():
    sync = Frame(ids.SYNC, b"")
    tpdo = [pdo.pack_tpdo1(n, 0x0637, 1000 * n, 10 * n) for n in ids.DRIVE_NODE_IDS]
    rpdo = [pdo.pack_rpdo1(n, 0x000F, 10 * n) for n in ids.DRIVE_NODE_IDS]
    return sync, tpdo, rpdo


def lockstep_cycles(n_cycles: int) -> float:
    """Seconds for n_cycles on the lockstep bus."""
    from hostsim.bus import LockstepBus

    bus = LockstepBus()
    ports = [bus.attach("p%d" % i) for i in range(N_PARTIES)]
    inboxes = [[] for _ in ports]
    sync, tpdo, rpdo = _frames()
    now = 0

    def drain(now):
        while True:
            t = bus.next_event_us()
            if t is None:
                return now
            now = max(now, t)
            delivered = bus.deliver_due(now)
            if delivered is not None:
                sender, frame = delivered
                for port in ports:
                    if port != sender:
                        inboxes[port].append(frame)
            bus.start_if_idle(now)

    t0 = time.perf_counter()
    for _ in range(n_cycles):
        bus.queue(0, sync)
        bus.start_if_idle(now)
        now = drain(now)
        for rod in range(4):
            bus.queue(rod + 1, tpdo[rod])
        bus.start_if_idle(now)
        now = drain(now)
        for rod in range(4):
            bus.queue(0, rpdo[rod])
        bus.start_if_idle(now)
        now = drain(now)
        for inbox in inboxes:
            inbox.clear()
        now += 1000
    return time.perf_counter() - t0


def virtual_cycles(n_cycles: int) -> float:
    """Seconds for n_cycles on python-can's virtual interface."""
    import can

    buses = [
        can.Bus(interface="virtual", channel="exohil-bench", receive_own_messages=False)
        for _ in range(N_PARTIES)
    ]
    try:

        def msg(frame):
            return can.Message(arbitration_id=frame.can_id, data=frame.data, is_extended_id=False)

        sync, tpdo, rpdo = _frames()
        sync_m, tpdo_m, rpdo_m = msg(sync), [msg(f) for f in tpdo], [msg(f) for f in rpdo]
        inboxes = [[] for _ in buses]

        def drain():
            for bus, inbox in zip(buses, inboxes, strict=True):
                while True:
                    m = bus.recv(timeout=0)
                    if m is None:
                        break
                    inbox.append(m)

        t0 = time.perf_counter()
        for _ in range(n_cycles):
            buses[0].send(sync_m)
            drain()
            for rod in range(4):
                buses[rod + 1].send(tpdo_m[rod])
            drain()
            for rod in range(4):
                buses[0].send(rpdo_m[rod])
            drain()
            for inbox in inboxes:
                inbox.clear()
        return time.perf_counter() - t0
    finally:
        for bus in buses:
            bus.shutdown()


@benchmark(
    "bus_virtual",
    "lockstep bus vs python-can virtual: SYNC, 4 TPDO1, 4 RPDO1 among five parties",
)
def bench_bus_virtual(ctx) -> dict:
    n = ctx.sizes.bus_cycles
    lock, virt = [], []
    for _ in range(ctx.sizes.repeats):
        lock.append(lockstep_cycles(n))
        virt.append(virtual_cycles(n))
    ratio = summary([v / lk for v, lk in zip(virt, lock, strict=True)])
    return {
        "cycles": n,
        "lockstep_us_per_cycle": summary([x * 1e6 / n for x in lock]),
        "virtual_us_per_cycle": summary([x * 1e6 / n for x in virt]),
        "bus_vs_python_can_virtual": ratio,
        "headline": {"bus_vs_python_can_virtual": ratio},
    }
