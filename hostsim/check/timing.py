"""Timing rules: heartbeat periods and consumer times, SYNC period and counter, the cyclic
PDOs around each SYNC (TPDO1 within the controller's deadline, TPDO2 every 10th SYNC, one
RPDO1 per cycle).

Bounds come from what the controller wrote in the trace (0x1006, 0x1017, 0x1016, 0x1019,
0x1801:2) and from protocol/contract.py (TPDO1_DEADLINE_US). The 10 % tolerance of the
periods is exohil's: CiA 301 leaves it to the integrator, and a tenth of a period is far
above a real-time timer's jitter yet well below the 2.5 periods a consumer waits
(contract.CONSUMER_SLACK_NUM / _DEN). SYNC intervals are also kept as a histogram (one bin
per microsecond, bounded) for the summary's min, median, p99 and max. Times in microseconds.
"""

from hostsim.check import context as ctx
from protocol import contract, nmt

TOLERANCE_DEN = 10  # a period may be off by a tenth of it
_HISTOGRAM_BINS = 1 << 16  # intervals beyond 65.5 ms count in the last bin


class Producer:
    __slots__ = ("reference", "state", "alive")

    def __init__(self):
        self.reference = None  # the last heartbeat, boot-up or period change
        self.state = None
        self.alive = False


class HeartbeatRules:
    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network
        self.producers = {n: Producer() for n in network.drives}
        self.producers[network.controller_id] = Producer()
        network.param_listeners.append(self._written)

    def _period_ms(self, node_id) -> int:
        if node_id == self.net.controller_id:
            return self.net.heartbeat_ms
        return self.net.drives[node_id].param(ctx.HEARTBEAT)

    def _written(self, t, drive, key, _value):
        if key == ctx.HEARTBEAT:
            producer = self.producers[drive.node_id]
            if producer.reference is not None:
                producer.reference = t  # the producer's timer restarts with its new period

    def heartbeat(self, t, can_id, node_id, state):
        producer = self.producers[node_id]
        if state == nmt.STATE_BOOTUP:
            producer.reference, producer.state, producer.alive = t, state, True
            return
        period_us = self._period_ms(node_id) * 1000
        if producer.reference is not None and period_us and state == producer.state:
            self._interval(t, can_id, node_id, t - producer.reference, period_us)
        if node_id == self.net.controller_id and producer.reference is not None:
            self._consumer(t, can_id, t - producer.reference)
        producer.reference, producer.state, producer.alive = t, state, True

    def _interval(self, t, can_id, node_id, interval, period_us, at_end=False):
        self.f.check("HB-PERIOD")
        slack = period_us // TOLERANCE_DEN
        late = interval > period_us + slack
        if late or (not at_end and interval < period_us - slack):
            who = "controller" if node_id == self.net.controller_id else f"drive {node_id}"
            self.f.violate(
                t,
                "HB-PERIOD",
                can_id,
                f"{who}'s heartbeat every {period_us} us +-{slack} (0x1017)",
                f"{interval} us" + (" to the end of the trace, none came" if at_end else ""),
            )

    def _consumer(self, t, can_id, gap):
        if not self.net.consumer_ms:
            return
        self.f.check("HB-CONSUMER")
        if gap > self.net.consumer_ms * 1000:
            self.f.violate(
                t,
                "HB-CONSUMER",
                can_id,
                f"controller's heartbeat within the drives' consumer time "
                f"{self.net.consumer_ms * 1000} us (0x1016)",
                f"a gap of {gap} us",
            )

    def finish(self, t_end):
        for node_id, producer in self.producers.items():
            period_us = self._period_ms(node_id) * 1000
            if producer.alive and period_us and producer.reference is not None:
                can_id = 0x700 + node_id
                gap = t_end - producer.reference
                if gap > period_us + period_us // TOLERANCE_DEN:
                    self._interval(t_end, can_id, node_id, gap, period_us, at_end=True)
                if node_id == self.net.controller_id:
                    self._consumer(t_end, can_id, gap)


class SyncStats:
    """Histogram of SYNC intervals (us), constant memory."""

    def __init__(self):
        self.bins = {}
        self.n = 0
        self.lo = None
        self.hi = None

    def add(self, interval):
        self.n += 1
        key = min(interval, _HISTOGRAM_BINS)
        self.bins[key] = self.bins.get(key, 0) + 1
        self.lo = interval if self.lo is None else min(self.lo, interval)
        self.hi = interval if self.hi is None else max(self.hi, interval)

    def quantile(self, q_num, q_den):
        """The smallest interval with at least q of them at or below it."""
        need = (self.n * q_num + q_den - 1) // q_den
        seen = 0
        for key in sorted(self.bins):
            seen += self.bins[key]
            if seen >= max(1, need):
                return key
        return None

    def as_dict(self):
        if not self.n:
            return {"intervals": 0}
        return {
            "intervals": self.n,
            "min_us": self.lo,
            "median_us": self.quantile(1, 2),
            "p99_us": self.quantile(99, 100),
            "max_us": self.hi,
        }


class _Cyclic:
    __slots__ = ("tpdo1_due", "syncs_since_tpdo2", "tpdo2_seen", "rpdo1", "rpdo1_started")

    def __init__(self):
        self.tpdo1_due = None  # time of the SYNC whose TPDO1 is still awaited
        self.syncs_since_tpdo2 = 0
        self.tpdo2_seen = False
        self.rpdo1 = 0  # RPDO1 frames in the running cycle
        self.rpdo1_started = False


class SyncPdoRules:
    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network
        self.last_sync = None
        self.counter = None
        self.stats = SyncStats()
        self.cyclic = {n: _Cyclic() for n in network.drives}
        self.operational_at_sync = {n: False for n in network.drives}

    def sync_length(self) -> int:
        return 1 if self._overflow() else 0

    def _overflow(self) -> int:
        for drive in self.net.drives.values():
            if drive.param(ctx.SYNC_OVERFLOW):
                return drive.param(ctx.SYNC_OVERFLOW)
        return 0

    def sync(self, t, can_id, data):
        if self.last_sync is not None:
            interval = t - self.last_sync
            self.stats.add(interval)
            self.f.check("SYNC-PERIOD")
            cycle = self.net.cycle_us
            slack = cycle // TOLERANCE_DEN
            if abs(interval - cycle) > slack:
                self.f.violate(
                    t,
                    "SYNC-PERIOD",
                    can_id,
                    f"SYNC every {cycle} us +-{slack} (0x1006)",
                    f"{interval} us",
                )
        overflow = self._overflow()
        if overflow and len(data) == 1:
            self.f.check("SYNC-COUNTER")
            expected = 1 if self.counter is None or self.counter >= overflow else self.counter + 1
            if self.counter is not None and data[0] != expected:
                self.f.violate(
                    t,
                    "SYNC-COUNTER",
                    can_id,
                    f"counter {expected} (1..{overflow}, 0x1019)",
                    f"counter {data[0]}",
                )
            self.counter = data[0]
        self._close_cycle(t)
        self.last_sync = t

    def _close_cycle(self, t):
        for node_id, drive in self.net.drives.items():
            c = self.cyclic[node_id]
            if c.tpdo1_due is not None:
                self._tpdo1_missing(t, node_id, c.tpdo1_due)
            closing = self.last_sync is not None and self.operational_at_sync[node_id]
            if closing and c.rpdo1_started and drive.operational():
                self.f.check("PDO-RPDO1")
                if c.rpdo1 != 1:
                    self.f.violate(
                        t,
                        "PDO-RPDO1",
                        0x200 + node_id,
                        f"one RPDO1 to drive {node_id} between two SYNCs",
                        f"{c.rpdo1}",
                    )
            c.rpdo1 = 0
            operational = drive.operational()
            self.operational_at_sync[node_id] = operational
            if not operational:
                c.rpdo1_started = False
                c.tpdo2_seen = False
                c.syncs_since_tpdo2 = 0
                continue
            c.tpdo1_due = t
            c.syncs_since_tpdo2 += 1
            every = drive.param(ctx.TPDO2_TYPE)
            if c.tpdo2_seen and c.syncs_since_tpdo2 > every:
                self.f.check("PDO-TPDO2")
                self.f.violate(
                    t,
                    "PDO-TPDO2",
                    0x280 + node_id,
                    f"drive {node_id}'s TPDO2 on every {every}th SYNC (0x1801:2)",
                    f"none for {c.syncs_since_tpdo2 - 1} SYNCs",
                )
                c.syncs_since_tpdo2 = 1

    def _tpdo1_missing(self, t, node_id, sync_t):
        self.f.check("PDO-TPDO1")
        self.f.violate(
            t,
            "PDO-TPDO1",
            0x180 + node_id,
            f"drive {node_id}'s TPDO1 within {contract.TPDO1_DEADLINE_US} us of the SYNC",
            "none before the next SYNC" if t != sync_t else "none",
        )
        self.cyclic[node_id].tpdo1_due = None

    def tpdo1(self, t, can_id, node_id):
        c = self.cyclic[node_id]
        self.f.check("PDO-TPDO1")
        if c.tpdo1_due is None:
            if self.operational_at_sync[node_id]:
                self.f.violate(
                    t,
                    "PDO-TPDO1",
                    can_id,
                    f"one TPDO1 of drive {node_id} per SYNC",
                    "a second one",
                )
            return
        latency = t - c.tpdo1_due
        c.tpdo1_due = None
        if latency > contract.TPDO1_DEADLINE_US:
            self.f.violate(
                t,
                "PDO-TPDO1",
                can_id,
                f"drive {node_id}'s TPDO1 within {contract.TPDO1_DEADLINE_US} us of the SYNC",
                f"{latency} us after it",
            )

    def tpdo2(self, t, can_id, node_id):
        c = self.cyclic[node_id]
        every = self.net.drives[node_id].param(ctx.TPDO2_TYPE)
        if c.tpdo2_seen:
            self.f.check("PDO-TPDO2")
            if c.syncs_since_tpdo2 != every:
                self.f.violate(
                    t,
                    "PDO-TPDO2",
                    can_id,
                    f"drive {node_id}'s TPDO2 on every {every}th SYNC (0x1801:2)",
                    f"after {c.syncs_since_tpdo2} SYNCs",
                )
        c.tpdo2_seen = True
        c.syncs_since_tpdo2 = 0

    def rpdo1(self, t, node_id):
        c = self.cyclic[node_id]
        c.rpdo1 += 1
        c.rpdo1_started = True

    def finish(self, t_end):
        if self.last_sync is not None:
            gap = t_end - self.last_sync
            cycle = self.net.cycle_us
            if gap > cycle + cycle // TOLERANCE_DEN:
                self.f.check("SYNC-PERIOD")
                self.f.violate(
                    t_end,
                    "SYNC-PERIOD",
                    0x080,
                    f"SYNC every {cycle} us +-{cycle // TOLERANCE_DEN} (0x1006)",
                    f"none for the last {gap} us of the trace",
                )
        for node_id, c in self.cyclic.items():
            if c.tpdo1_due is not None and t_end - c.tpdo1_due > contract.TPDO1_DEADLINE_US:
                self._tpdo1_missing(t_end, node_id, c.tpdo1_due)
