"""The controller node pinned by scripted frame exchanges, through its node interface only.

Golden exchanges in the manner of python-canopen's test/test_sdo.py: four scripted drives
answer the controller's SDO requests from a protocol/od.py object dictionary, send boot-up
and heartbeats, and a TPDO1 on every SYNC whose statusword either follows the CiA 402 table
on the controlwords they receive (applied at the next SYNC, as RPDO1 is synchronous) or is
the one the test chooses. A small event loop delivers the frames with fixed latencies and
steps the controller after every reception and at its next_step_us(), as the node
contract (protocol/node.py) says a runner must.

The controller is used through receive / step / next_step_us and a few documented
attributes only (phase and the PHASE_* constants, stop_reason, request_reset,
master.config_error, stale_rods, rejected_frames), so that the tests hold across a rewrite
of its internals. Times are integer microseconds.
"""

import heapq
from itertools import pairwise

import pytest

from firmware.canopen_master import IGNORED_SDO_MISMATCH
from firmware.controller import (
    PHASE_BOOT,
    PHASE_FAILED,
    PHASE_NAMES,
    PHASE_RUN,
    PHASE_STOPPED,
    ControllerConfig,
    ControllerNode,
)
from hostsim.tuning import design_pd
from protocol import cia402, contract, emcy, ids, nmt, pdo, sdo, units
from protocol.frame import Frame
from protocol.od import ObjectDictionary

CYCLE_US = units.DEFAULT_CYCLE_US
DEADLINE_US = contract.TPDO1_DEADLINE_US
HEARTBEAT_US = contract.HEARTBEAT_PERIOD_MS * 1000
SDO_LATENCY_US = 150
TPDO1_LATENCY_US = 300  # plus 20 us per node id: the four arrive in a known order
BOOT_US = 1000  # drive n sends its boot-up at BOOT_US + 10 n
NODES = ids.DRIVE_NODE_IDS

_VOLTAGE_STATES = (
    cia402.READY_TO_SWITCH_ON,
    cia402.SWITCHED_ON,
    cia402.OPERATION_ENABLED,
    cia402.QUICK_STOP_ACTIVE,
    cia402.FAULT_REACTION_ACTIVE,
)


def statusword_of(state):
    word = cia402.STATE_STATUS_BITS[state] | cia402.SW_REMOTE
    if state in _VOLTAGE_STATES:
        word |= cia402.SW_VOLTAGE_ENABLED
    return word


# -- the scripted drive ----------------------------------------------------------------------
class ScriptedDrive:
    """A fake CiA 402 drive at node_id: what it answers is what the test scripts.

    follow: run the CiA 402 transition table on the controlword of the last RPDO1 at each
    SYNC (a quick stop completes one SYNC later; a fault reset is refused while
    `fault_persists`); otherwise `state` stays what the test sets.
    tpdo1_hook(sync_number, frame) -> the frame to send instead, or None to send nothing.
    Its heartbeat period is its 0x1017 (0: none); NMT reset node makes it boot again.
    sdo_hook(request, response) -> the response to send instead (None: send nothing).
    """

    def __init__(self, node_id, boot_us=None):
        self.node_id = node_id
        self.od = ObjectDictionary(node_id)
        self.boot_us = BOOT_US + 10 * node_id if boot_us is None else boot_us
        self.next_heartbeat_us = self.boot_us  # None: silent
        self.nmt_state = nmt.STATE_BOOTUP
        self.state = cia402.SWITCH_ON_DISABLED
        self.follow = True
        self.fault_persists = False
        # about the neutral posture (271.57 mm), so that the supervisor sees one rigid posture
        self.position_inc = 873000 + 1000 * node_id
        self.step_inc = 0  # the rod moves this much per SYNC, whatever the torque
        self.answer_sdo = True
        self.sdo_hook = None
        self.tpdo1_hook = None
        self.sync_count = 0
        self.sdo_requests = []  # request frames, in order
        self.sdo_in_flight = 0
        self.max_sdo_in_flight = 0
        self.nmt_commands = []
        self.reported = {}  # sync number -> (statusword, position_inc) sent in TPDO1
        self.rpdo1 = []  # (sync number it followed, t, controlword, torque)
        self.pending_controlword = None
        self.last_controlword = 0

    # host side
    def timer_us(self):
        return self.next_heartbeat_us

    def on_timer(self, now_us):
        state = self.nmt_state
        period_us = self.od.get(0x1017) * 1000  # the producer time the controller set
        self.next_heartbeat_us = now_us + period_us if period_us else None
        if state == nmt.STATE_BOOTUP:
            self.nmt_state = nmt.STATE_PRE_OPERATIONAL
        return nmt.heartbeat_frame(self.node_id, state)

    # the bus side: frames the controller sent; returns [(delay_us, frame)] to answer
    def receive(self, frame, now_us):
        cob = frame.can_id
        if cob == ids.sdo_rx_id(self.node_id):
            return self._sdo(frame)
        if cob == ids.NMT:
            command = nmt.parse_command(frame)
            if command is not None and command[1] in (0, self.node_id):
                self.nmt_commands.append(command[0])
                if command[0] == nmt.CMD_START:
                    self.nmt_state = nmt.STATE_OPERATIONAL
                elif command[0] == nmt.CMD_RESET_NODE:  # boots again, its settings kept
                    self.nmt_state = nmt.STATE_BOOTUP
                    self.next_heartbeat_us = now_us + BOOT_US + 10 * self.node_id
                    self.state = cia402.SWITCH_ON_DISABLED
            return []
        if cob == ids.SYNC:
            return self._sync(frame)
        if cob == ids.rpdo1_id(self.node_id):
            values = pdo.unpack_rpdo1(frame)
            if values is not None:
                self.rpdo1.append((self.sync_count - 1, now_us, values[0], values[1]))
                self.pending_controlword = values[0]
        return []

    def _sdo(self, request):
        self.sdo_requests.append(request)
        self.sdo_in_flight += 1
        self.max_sdo_in_flight = max(self.max_sdo_in_flight, self.sdo_in_flight)
        if not self.answer_sdo:
            return []
        response = sdo.serve(self.od, request, self.node_id)
        if self.sdo_hook is not None:
            response = self.sdo_hook(request, response)
        if response is None:
            return []
        self.sdo_in_flight -= 1
        return [(SDO_LATENCY_US, response)]

    def _sync(self, frame):
        n = self.sync_count
        self.sync_count += 1
        if self.follow:
            if self.state == cia402.QUICK_STOP_ACTIVE:
                self.state = cia402.SWITCH_ON_DISABLED  # ramp done (0x605A = 2)
            if self.pending_controlword is not None:
                self._apply(self.pending_controlword)
        self.pending_controlword = None
        self.position_inc += self.step_inc
        if self.nmt_state != nmt.STATE_OPERATIONAL:
            return []
        sw = statusword_of(self.state)
        # a load cell is never still: +-0.5 N of dither, or the supervisor sees it stuck
        force_dN = (n * 7 + self.node_id) % 11 - 5
        # bits 14-15 echo the SYNC counter's low bits, as the drive contract asks
        echo = (frame.data[0] & 3) << cia402.SW_SYNC_ECHO_SHIFT if frame.data else 0
        frame = pdo.pack_tpdo1(self.node_id, sw | echo, self.position_inc, force_dN)
        if self.tpdo1_hook is not None:
            frame = self.tpdo1_hook(n, frame)
        if frame is None:
            return []
        self.reported[n] = (sw, self.position_inc)
        return [(TPDO1_LATENCY_US + 20 * self.node_id, frame)]

    def _apply(self, controlword):
        command = cia402.decode_controlword(controlword, self.last_controlword)
        self.last_controlword = controlword
        if self.state == cia402.FAULT:
            if command == cia402.CMD_FAULT_RESET and not self.fault_persists:
                self.state = cia402.SWITCH_ON_DISABLED
            return
        if self.state == cia402.OPERATION_ENABLED and command == cia402.CMD_QUICK_STOP:
            self.state = cia402.QUICK_STOP_ACTIVE
            return
        nxt = cia402.TRANSITIONS.get((self.state, command))
        if nxt is not None:
            self.state = nxt[0]

    # what the test reads back
    def controlwords(self):
        return [cw for _n, _t, cw, _tq in self.rpdo1]

    def rpdo1_of_cycle(self, n):
        rows = [r for r in self.rpdo1 if r[0] == n]
        assert len(rows) == 1, "drive %d: %d RPDO1 after SYNC %d" % (self.node_id, len(rows), n)
        return rows[0]

    def fault_reset_edges(self):
        """How many controlwords raised bit 7 (a fault reset) over the run."""
        edges = 0
        previous = 0
        for cw in self.controlwords():
            if cw & cia402.CW_FAULT_RESET and not previous & cia402.CW_FAULT_RESET:
                edges += 1
            previous = cw
        return edges


# -- the event loop --------------------------------------------------------------------------
class Rig:
    """The controller and four scripted drives on an ideal bus: frames from the controller
    reach the drives at once, the drives answer after their latencies."""

    def __init__(self, controller, drives):
        self.controller = controller
        self.drives = drives
        self.now_us = 0
        self.sent = []  # (t, frame) the controller transmitted
        self._queue = []  # (t, seq, frame) on their way to the controller
        self._seq = 0

    def inject(self, t, frame):
        """A frame that reaches the controller at t (from a drive, or garbage)."""
        heapq.heappush(self._queue, (t, self._seq, frame))
        self._seq += 1

    def _next_time(self):
        times = [self._queue[0][0]] if self._queue else []
        due = self.controller.next_step_us()
        if due is not None:
            times.append(due)
        times += [d.timer_us() for d in self.drives if d.timer_us() is not None]
        return min(times) if times else None

    def _step(self, t):
        for frame in self.controller.step(t):
            self.sent.append((t, frame))
            for drive in self.drives:
                for delay, answer in drive.receive(frame, t):
                    self.inject(t + delay, answer)

    def run_until(self, end_us):
        same = 0
        while True:
            t = self._next_time()
            if t is None or t > end_us:
                break
            if t <= self.now_us:
                t = self.now_us
                same += 1
                assert same < 1000, "event loop stuck at %d us" % t
            else:
                same = 0
            self.now_us = t
            for drive in self.drives:
                if drive.timer_us() is not None and drive.timer_us() <= t:
                    self.inject(t, drive.on_timer(t))
            while self._queue and self._queue[0][0] <= t:
                _, _, frame = heapq.heappop(self._queue)
                if self.controller.receive(frame, t):
                    self._step(t)
            due = self.controller.next_step_us()
            if due is not None and due <= t:
                self._step(t)
        self.now_us = max(self.now_us, end_us)

    # views of what the controller sent
    def sent_ids(self, can_id):
        return [(t, f) for t, f in self.sent if f.can_id == can_id]

    def sync_times(self):
        return [t for t, _f in self.sent_ids(ids.SYNC)]

    def sdo_sent(self):
        return [(t, f) for t, f in self.sent if ids.SDO_RX_BASE < f.can_id <= ids.SDO_RX_BASE + 127]

    def run_cycles(self, n):
        """Run through n more SYNCs and the control of the last one (its deadline)."""
        syncs = self.sync_times()
        assert syncs, "no SYNC yet"
        self.run_until(syncs[-1] + n * CYCLE_US + DEADLINE_US)

    def run_to_phase(self, phase, limit_us=400_000):
        end = self.now_us + limit_us
        while self.controller.phase != phase:
            t = self._next_time()
            assert t is not None and t <= end, "no %s before %d us (in %s)" % (
                PHASE_NAMES[phase],
                end,
                PHASE_NAMES[self.controller.phase],
            )
            self.run_until(t)


# -- a reference of our own ------------------------------------------------------------------
class HoldReference:
    """Holds each rod where it was when the run (re)started: velocity and acceleration 0.
    Records every start(now_us, positions_um) so that tests can see where it restarted."""

    def __init__(self):
        self.starts = []

    def new(self):
        return _Hold(self)


class _Hold:
    def __init__(self, owner):
        self.owner = owner
        self.positions_um = [units.ROD_MIN_LENGTH_UM] * ids.N_RODS

    def start(self, now_us, positions_um):
        self.positions_um = list(positions_um)
        self.owner.starts.append((now_us, list(positions_um)))

    def evaluate(self, now_us):
        return list(self.positions_um), [0] * ids.N_RODS, [0] * ids.N_RODS


def make_rig(**drive_options):
    reference = HoldReference()
    controller = ControllerNode(ControllerConfig(design_pd(), reference))
    drives = [ScriptedDrive(n) for n in NODES]
    for drive in drives:
        for name, value in drive_options.items():
            setattr(drive, name, value)
    rig = Rig(controller, drives)
    rig.reference = reference
    return rig


def running_rig(**drive_options):
    rig = make_rig(**drive_options)
    rig.run_to_phase(PHASE_RUN)
    rig.run_cycles(5)
    return rig


def expected_sdo_requests(node_id, steps):
    out = []
    for index, subindex, value, mask, size in steps:
        if mask:
            out.append(sdo.upload_request(node_id, index, subindex))
        else:
            data = value.to_bytes(size, "little")
            out.append(sdo.download_request(node_id, index, subindex, data))
    return out


def rejected(controller):
    return controller.rejected_frames + controller.master.rejected_frames


def assert_never_started(rig):
    assert rig.sent_ids(ids.NMT) == []
    assert rig.sync_times() == []
    for drive in rig.drives:
        assert drive.nmt_commands == []


SETUP = contract.sdo_setup(
    ids.CONTROLLER_NODE_ID,
    contract.HEARTBEAT_PERIOD_MS,
    CYCLE_US,
    design_pd().torque_limit_permille,
)


# -- boot ------------------------------------------------------------------------------------
def test_full_boot_sdo_setup_nmt_start_sync_enable_run():
    rig = make_rig()
    drives = rig.drives
    rig.run_to_phase(PHASE_RUN)
    rig.run_cycles(120)  # past two of the controller's heartbeat periods
    # every drive got exactly the contract's set-up, in order, one request at a time
    for drive in drives:
        assert drive.sdo_requests == expected_sdo_requests(drive.node_id, SETUP)
        assert drive.max_sdo_in_flight == 1
    # and its object dictionary took it
    od = drives[2].od
    assert od.get(0x6060) == cia402.MODE_CYCLIC_SYNC_TORQUE
    assert od.get(0x1017) == contract.HEARTBEAT_PERIOD_MS
    assert od.get(0x1016, 1) == (ids.CONTROLLER_NODE_ID << 16) | contract.consumer_time_ms(
        contract.HEARTBEAT_PERIOD_MS
    )
    assert od.get(0x1400, 5) == contract.rpdo_deadline_ms(CYCLE_US)
    assert od.get(0x6072) == design_pd().torque_limit_permille
    # nothing before every drive had booted
    first_t = rig.sent[0][0]
    assert first_t >= max(d.boot_us for d in drives)
    # one NMT start of all nodes, after the last SDO exchange, before the first SYNC
    nmt_frames = rig.sent_ids(ids.NMT)
    assert [f for _t, f in nmt_frames] == [nmt.command_frame(nmt.CMD_START, nmt.ALL_NODES)]
    t_start = nmt_frames[0][0]
    assert max(t for t, _f in rig.sdo_sent()) < t_start
    assert all(d.nmt_commands == [nmt.CMD_START] for d in drives)
    syncs = rig.sync_times()
    assert t_start < syncs[0] <= t_start + CYCLE_US
    assert {b - a for a, b in pairwise(syncs)} == {CYCLE_US}
    counters = [f.data[0] for _t, f in rig.sent_ids(ids.SYNC)]  # 0x1019: 1..240, then 1
    assert counters == [n % contract.SYNC_COUNTER_OVERFLOW + 1 for n in range(len(counters))]
    # the controller's own heartbeat, operational, at least every period once started
    own_heartbeat = rig.sent_ids(ids.heartbeat_id(ids.CONTROLLER_NODE_ID))
    beats = [t for t, _f in own_heartbeat]
    assert len(beats) >= 3 and beats[0] <= syncs[0]
    assert all(f.data == bytes((nmt.STATE_OPERATIONAL,)) for _t, f in own_heartbeat)
    assert all(b - a <= HEARTBEAT_US for a, b in pairwise(beats))
    # enable sequence: SWITCH ON DISABLED -> shutdown, READY TO SWITCH ON -> enable operation
    for drive in drives:
        assert drive.controlwords()[:3] == [
            cia402.CONTROLWORD_SHUTDOWN,
            cia402.CONTROLWORD_ENABLE_OPERATION,
            cia402.CONTROLWORD_ENABLE_OPERATION,
        ]
        for n, _t, cw, torque in drive.rpdo1:
            state = cia402.state_from_statusword(drive.reported[n][0])
            if state == cia402.SWITCH_ON_DISABLED:
                assert cw == cia402.CONTROLWORD_SHUTDOWN
            else:
                assert state == cia402.OPERATION_ENABLED or n < 3  # enabled from SYNC 2 on
                assert cw == cia402.CONTROLWORD_ENABLE_OPERATION
            if state != cia402.OPERATION_ENABLED:
                assert torque == 0
    assert rig.controller.phase == PHASE_RUN
    # one RPDO1 per rod after every SYNC, within the cycle's deadline
    for n, t_sync in enumerate(syncs):
        for drive in drives:
            _n, t, _cw, _tq = drive.rpdo1_of_cycle(n)
            assert t_sync < t <= t_sync + DEADLINE_US
    rpdo_ids = {ids.rpdo1_id(n) for n in NODES}
    cut = syncs + [rig.now_us + 1]
    for a, b in pairwise(cut):
        in_cycle = [f.can_id for t, f in rig.sent if a <= t < b and f.can_id in rpdo_ids]
        assert sorted(in_cycle) == sorted(rpdo_ids)


def test_enable_controlwords_follow_each_statusword():
    rig = make_rig(follow=False)
    chosen = (
        cia402.SWITCH_ON_DISABLED,
        cia402.READY_TO_SWITCH_ON,
        cia402.SWITCHED_ON,
        cia402.OPERATION_ENABLED,
    )
    for drive, state in zip(rig.drives, chosen, strict=True):
        drive.state = state
    rig.run_until(200_000)
    expected = (
        cia402.CONTROLWORD_SHUTDOWN,
        cia402.CONTROLWORD_ENABLE_OPERATION,
        cia402.CONTROLWORD_ENABLE_OPERATION,
        cia402.CONTROLWORD_ENABLE_OPERATION,
    )
    for drive, cw in zip(rig.drives, expected, strict=True):
        assert len(drive.rpdo1) > 20
        assert set(drive.controlwords()) == {cw}
        assert {tq for *_x, tq in drive.rpdo1} == {0}
    assert rig.controller.phase != PHASE_RUN  # not every drive is enabled
    # a drive in FAULT while enabling is not reset: that takes request_reset; the controller
    # stops (quick stop to all) so that the operator's reset has something to act on
    rig.drives[0].state = cia402.FAULT
    rig.run_cycles(10)
    n = rig.drives[0].sync_count - 10
    assert all(not cw & cia402.CW_FAULT_RESET for k, _t, cw, _tq in rig.drives[0].rpdo1 if k >= n)
    assert rig.controller.phase == PHASE_STOPPED
    assert "drive 1 in FAULT while enabling" in rig.controller.stop_reason
    # category 1: quick stop, and once the (resting) rod has shown rest_cycles fresh
    # samples at rest, disable voltage
    words = rig.drives[1].controlwords()
    stop_words = words[words.index(cia402.CONTROLWORD_QUICK_STOP) :]
    n_quick = stop_words.index(cia402.CONTROLWORD_DISABLE_VOLTAGE)
    assert set(stop_words[:n_quick]) == {cia402.CONTROLWORD_QUICK_STOP}
    assert set(stop_words[n_quick:]) == {cia402.CONTROLWORD_DISABLE_VOLTAGE}
    # all four enabled again on their own: still no RUN without the operator's reset
    for drive in rig.drives:
        drive.state = cia402.OPERATION_ENABLED
    rig.run_cycles(10)
    assert rig.controller.phase == PHASE_STOPPED
    rig.controller.request_reset()
    rig.run_cycles(3)
    assert rig.controller.phase == PHASE_RUN


def test_boot_waits_for_every_drive_and_sends_nothing():
    rig = make_rig()
    rig.drives[3].next_heartbeat_us = None  # drive 4 never boots
    rig.run_until(1_000_000)
    assert rig.controller.phase == PHASE_BOOT
    assert rig.sent == []
    assert all(d.sdo_requests == [] for d in rig.drives)
    # drive 4 boots: the set-up starts, for all four
    rig.drives[3].next_heartbeat_us = 1_000_500
    rig.run_until(1_000_500 + SDO_LATENCY_US // 2)
    assert [len(d.sdo_requests) for d in rig.drives] == [1, 1, 1, 1]
    assert all(t >= 1_000_500 for t, _f in rig.sent)


# -- failed configurations -------------------------------------------------------------------
def test_sdo_abort_fails_the_configuration_for_good():
    rig = make_rig()
    drive = rig.drives[2]
    drive.od.guard = lambda index, sub, value: sdo.ABORT_VALUE_RANGE if index == 0x6060 else 0
    rig.run_until(500_000)
    controller = rig.controller
    assert controller.phase == PHASE_FAILED
    assert controller.master.config_error == (3, 0x6060, 0, sdo.ABORT_VALUE_RANGE)
    assert "drive 3" in controller.stop_reason
    assert "0x%08X" % sdo.ABORT_VALUE_RANGE in controller.stop_reason
    step_6060 = [step[0] for step in SETUP].index(0x6060)
    assert drive.sdo_requests[-1] == expected_sdo_requests(3, SETUP)[step_6060]  # nothing after
    assert_never_started(rig)
    # however it is stepped and whatever it hears
    for t in range(500_000, 600_000, 997):
        controller.receive(pdo.pack_tpdo1(1, statusword_of(cia402.OPERATION_ENABLED), 0, 0), t)
        assert controller.step(t) == []
    assert_never_started(rig)


def test_sdo_timeout_fails_at_the_deadline_not_before():
    rig = make_rig()
    rig.drives[1].answer_sdo = False  # drive 2 never answers
    rig.run_until(BOOT_US + 40 + 20_000)
    controller = rig.controller
    (t_request, request), *rest = [(t, f) for t, f in rig.sdo_sent() if f.can_id == 0x602]
    assert rest == [] and request == sdo.upload_request(2, 0x1000, 0)
    assert controller.next_step_us() == t_request + contract.SDO_TIMEOUT_US
    assert controller.phase != PHASE_FAILED
    controller.step(t_request + contract.SDO_TIMEOUT_US - 1)
    rig.run_until(t_request + contract.SDO_TIMEOUT_US - 1)
    assert controller.phase != PHASE_FAILED
    rig.run_until(t_request + contract.SDO_TIMEOUT_US)
    assert controller.phase == PHASE_FAILED
    assert controller.master.config_error == (2, 0x1000, 0, sdo.ABORT_TIMEOUT)
    assert "drive 2" in controller.stop_reason
    assert "0x05040000" in controller.stop_reason
    rig.run_until(1_000_000)
    assert_never_started(rig)


@pytest.mark.parametrize(
    "index, value",
    [
        (0x1000, 0x00020191),  # another profile
        (0x1000, 0x00010192),  # CiA 402, but not a servo drive
        (0x1000, 0x10020192),  # servo drive with other bits in the upper word
        (0x6502, 0x00000180),  # CSV and CSP, no cyclic synchronous torque
        (0x6502, 0x00000000),
    ],
)
def test_drive_that_does_not_fit_is_refused(index, value):
    rig = make_rig()
    drive = rig.drives[3]
    drive.od.values[(index, 0)] = value
    rig.run_until(300_000)
    assert rig.controller.phase == PHASE_FAILED
    assert rig.controller.master.config_error[:3] == (4, index, 0)
    name = {0x1000: "device type", 0x6502: "supported drive modes"}[index]
    expected = {0x1000: "0x00020192", 0x6502: "0x00000200 under mask 0x00000200"}[index]
    assert rig.controller.stop_reason == "drive 4 %s 0x%04X:0 is 0x%08X, expected %s" % (
        name,
        index,
        value,
        expected,
    )
    # the refused drive gets no write at all after the check that failed
    assert drive.sdo_requests[-1] == sdo.upload_request(4, index, 0)
    assert_never_started(rig)


def test_cst_among_other_supported_modes_is_accepted():
    rig = make_rig()
    for drive in rig.drives:
        drive.od.values[(0x6502, 0)] = 0x00000380 | contract.CST_SUPPORTED_BIT
    rig.run_to_phase(PHASE_RUN)


def _tamper_at(step, change):
    """An sdo_hook that rewrites the response to set-up step `step` (0-based)."""
    count = [0]

    def hook(request, response):
        count[0] += 1
        if count[0] - 1 != step:
            return response
        return change(request, response)

    return hook


def _reindex(delta_index, delta_sub):
    def change(_request, response):
        data = bytearray(response.data)
        index = data[1] | (data[2] << 8)
        index += delta_index
        data[1], data[2] = index & 0xFF, index >> 8
        data[3] = (data[3] + delta_sub) & 0xFF
        return Frame(response.can_id, bytes(data))

    return change


def _step_of(index, subindex):
    """Position of (index, subindex) in the set-up list (the contract may insert steps)."""
    return [step[:2] for step in SETUP].index((index, subindex))


def _download_answer(_request, response):
    command = bytes((sdo.CS_DOWNLOAD_RESPONSE,))
    return Frame(response.can_id, command + response.data[1:4] + bytes(4))


def _upload_answer(_request, response):
    return Frame(response.can_id, bytes((0x4F,)) + response.data[1:4] + b"\x0a\x00\x00\x00")


@pytest.mark.parametrize(
    "step, change",
    [
        ((0x1000, 0), _reindex(1, 0)),  # 0x1001 answered for 0x1000
        ((0x6060, 0), _reindex(1, 0)),  # 0x6061 acknowledged for the 0x6060 write
        ((0x1016, 1), _reindex(0, 1)),  # 0x1016:2 acknowledged for 0x1016:1
        ((0x6502, 0), _download_answer),  # a download acknowledged for the 0x6502 upload
        ((0x1017, 0), _upload_answer),  # an upload answered for the 0x1017 write
    ],
    ids=["index-upload", "index-download", "subindex", "kind-upload", "kind-download"],
)
def test_response_to_another_request_is_ignored_and_the_request_times_out(step, change):
    # a response that does not answer the outstanding request (another object, or the
    # other kind of transfer) is not taken for its answer, whoever sent it: the request
    # then times out, as if no answer had come
    index, subindex = step
    rig = make_rig()
    rig.drives[0].sdo_hook = _tamper_at(_step_of(index, subindex), change)
    rig.run_until(300_000)
    assert rig.controller.phase == PHASE_FAILED
    assert rig.controller.master.config_error == (1, index, subindex, sdo.ABORT_TIMEOUT)
    assert rig.controller.master.ignored_frames[IGNORED_SDO_MISMATCH] == 1
    assert "drive 1" in rig.controller.stop_reason
    assert_never_started(rig)


# -- the cycle -------------------------------------------------------------------------------
K = 30  # the SYNC at which a TPDO1 goes missing, well into RUN


def _moving_run(hook=None):
    """Rods moving at 10 inc per cycle (5000 inc/s) against the hold reference; drive 2's
    TPDO1 goes through `hook`. Returns the rig after SYNC K + 5."""
    rig = make_rig(step_inc=10)
    rig.drives[1].tpdo1_hook = hook
    rig.run_to_phase(PHASE_RUN)
    assert rig.drives[1].sync_count < K - 10
    rig.run_until(rig.sync_times()[0] + (K + 5) * CYCLE_US + DEADLINE_US)
    return rig


def _torques(rig, node_id):
    return {n: tq for n, _t, _cw, tq in rig.drives[node_id - 1].rpdo1}


def test_missing_tpdo1_is_stale_at_the_deadline_not_fresh():
    fresh = _moving_run()
    missing = _moving_run(lambda n, f: None if n == K else f)

    def frozen_hook(n, frame):
        if n != K:
            return frame
        sw, pos, force = pdo.unpack_tpdo1(frame)
        return pdo.pack_tpdo1(2, sw, pos - 10, force)  # a real sample, at the old position

    frozen = _moving_run(frozen_hook)
    for rig in (fresh, missing, frozen):
        assert rig.controller.phase == PHASE_RUN
    # the cycle with the missing TPDO1 controls at its deadline, with RPDO1s for all four
    t_sync = missing.sync_times()[K]
    for drive in missing.drives:
        assert drive.rpdo1_of_cycle(K)[1] == t_sync + DEADLINE_US
    assert all(
        fresh.drives[0].rpdo1_of_cycle(n)[1] < fresh.sync_times()[n] + DEADLINE_US
        for n in range(K - 3, K + 3)
    )
    # that rod, and only once, is counted stale
    assert missing.controller.stale_rods == fresh.controller.stale_rods + 1
    a, b, c = _torques(fresh, 2), _torques(missing, 2), _torques(frozen, 2)
    assert all(a[n] == b[n] for n in range(K))
    # the stale cycle does not take the old position as a new sample (that would make
    # the velocity estimate 0, as the frozen sample does) ...
    assert b[K] != c[K]
    assert abs(b[K] - a[K]) < abs(c[K] - a[K])
    # ... and the next fresh sample is taken over its true interval (two cycles)
    assert all(a[n] == b[n] for n in range(K + 1, K + 5))
    assert c[K + 1] != a[K + 1]  # the frozen sample did disturb it: the check can see that
    for node in (1, 3, 4):
        assert _torques(missing, node) == _torques(fresh, node)


def test_drive_leaving_operation_enabled_stops_every_rod():
    rig = running_rig()
    controller = rig.controller
    t_next = rig.sync_times()[-1] + CYCLE_US
    # another drive's earlier warning, which is not why the rods stop
    rig.inject(t_next - 900, emcy.emcy_frame(1, emcy.CAN_OVERRUN, emcy.ERR_REG_COMMUNICATION))
    rig.run_until(t_next - 500)
    drive = rig.drives[2]
    rig.inject(t_next - 400, emcy.emcy_frame(3, emcy.OVER_CURRENT, 0x03, cia402.FAULT))
    drive.state = cia402.FAULT
    drive.fault_persists = True
    rig.run_cycles(1)
    n = drive.sync_count - 1
    assert controller.phase == PHASE_STOPPED
    for d in rig.drives:
        _n, _t, cw, torque = d.rpdo1_of_cycle(n)
        assert cia402.decode_controlword(cw, cia402.CONTROLWORD_ENABLE_OPERATION) == (
            cia402.CMD_QUICK_STOP
        )
        assert torque == 0
    assert "drive 3" in controller.stop_reason
    assert "0x2310" in controller.stop_reason
    assert "0x8110" not in controller.stop_reason
    # it stays stopped: no fault reset, no enable, no torque, without request_reset
    drive.fault_persists = False
    rig.run_cycles(200)
    assert controller.phase == PHASE_STOPPED
    for d in rig.drives:
        later = [r for r in d.rpdo1 if r[0] >= n]
        assert len(later) == 201
        for _n, _t, cw, torque in later:
            assert torque == 0
            assert not cw & (cia402.CW_FAULT_RESET | cia402.CW_ENABLE_OPERATION)
    assert drive.state == cia402.FAULT


def test_drive_disabled_without_emcy_stops_and_names_it():
    rig = running_rig()
    rig.drives[1].state = cia402.SWITCH_ON_DISABLED
    rig.run_cycles(1)
    assert rig.controller.phase == PHASE_STOPPED
    assert "drive 2" in rig.controller.stop_reason
    assert rig.controller.torque_permille == [0, 0, 0, 0]


def _stopped_by_persisting_fault():
    rig = running_rig(step_inc=0)
    drive = rig.drives[2]
    drive.state = cia402.FAULT
    drive.fault_persists = True
    rig.run_cycles(3)
    assert rig.controller.phase == PHASE_STOPPED
    return rig, drive


def _reset_and_run(rig, cycles):
    rig.controller.request_reset()
    rig.run_cycles(cycles)


def test_reset_refused_while_the_fault_persists_and_never_automatic():
    rig, drive = _stopped_by_persisting_fault()
    _reset_and_run(rig, 100)
    # the fault reset went out, once; the drive refused it: no RUN, no torque
    assert drive.fault_reset_edges() == 1
    assert drive.state == cia402.FAULT
    assert rig.controller.phase != PHASE_RUN
    n_reset = drive.sync_count - 100
    for d in rig.drives:
        assert {tq for k, _t, _cw, tq in d.rpdo1 if k >= n_reset - 3} == {0}
    # the cause goes away: the fault stays latched and nothing resets it by itself
    drive.fault_persists = False
    rig.run_cycles(200)
    assert drive.fault_reset_edges() == 1
    assert drive.state == cia402.FAULT
    assert rig.controller.phase != PHASE_RUN
    for d in rig.drives:
        assert {tq for *_x, tq in d.rpdo1[-200:]} == {0}


def test_reset_after_the_cause_is_gone_restarts_from_where_the_rods_are():
    rig, drive = _stopped_by_persisting_fault()
    for d in rig.drives:
        d.position_inc += 500 * d.node_id  # the rods moved while stopped
    drive.fault_persists = False
    _reset_and_run(rig, 1)
    assert drive.fault_reset_edges() == 1
    rig.run_to_phase(PHASE_RUN, limit_us=20 * CYCLE_US)
    rig.run_cycles(5)
    assert rig.controller.phase == PHASE_RUN
    assert all(d.state == cia402.OPERATION_ENABLED for d in rig.drives)
    assert all(d.controlwords()[-1] == cia402.CONTROLWORD_ENABLE_OPERATION for d in rig.drives)
    _t, positions_um = rig.reference.starts[-1]
    assert len(rig.reference.starts) == 2
    assert positions_um == [units.inc_to_rod_length_um(d.position_inc) for d in rig.drives]


def test_second_reset_after_the_cause_is_gone_completes_to_run():
    rig, drive = _stopped_by_persisting_fault()
    _reset_and_run(rig, 20)
    assert drive.state == cia402.FAULT
    drive.fault_persists = False
    rig.run_cycles(20)
    _reset_and_run(rig, 20)
    assert drive.fault_reset_edges() == 2
    assert rig.controller.phase == PHASE_RUN
    assert all(d.state == cia402.OPERATION_ENABLED for d in rig.drives)


# -- malformed frames ------------------------------------------------------------------------
def test_malformed_frames_are_rejected_and_never_raise():
    rig = make_rig()
    controller = rig.controller
    # during the SDO set-up: garbage on drive 2's SDO channel while its request is in flight
    rig.run_until(BOOT_US + 45)
    assert len(rig.drives[1].sdo_requests) == 1
    before = rejected(controller)
    t = rig.now_us + 10
    for frame in (
        Frame(ids.sdo_tx_id(2), bytes(5)),  # too short
        Frame(ids.sdo_tx_id(2), bytes((0xE0, 0x00, 0x10, 0)) + bytes(4)),  # unknown command
        Frame(ids.sdo_tx_id(2), bytes(8), is_extended=True),
        Frame(ids.heartbeat_id(3), bytes(2)),  # heartbeat of the wrong length
    ):
        rig.inject(t, frame)
    rig.run_until(t)
    assert rejected(controller) - before == 4
    assert controller.phase != PHASE_FAILED
    rig.run_to_phase(PHASE_RUN)  # the real answers still complete the set-up
    rig.run_cycles(5)
    # during RUN: a TPDO1 of the wrong length replaces drive 2's, an EMCY of the wrong
    # length that would read as over-current (rejected), and a well-formed SDO answer to
    # nothing (ignored: see the forged-frame tests)
    n_bad = rig.drives[1].sync_count + 1
    rig.drives[1].tpdo1_hook = lambda n, f: Frame(f.can_id, f.data[:7]) if n == n_bad else f
    before = rejected(controller)
    ignored_before = controller.master.ignored_total()
    stale_before = controller.stale_rods
    t = rig.sync_times()[-1] + CYCLE_US // 2
    rig.inject(t, Frame(ids.sdo_tx_id(1), bytes((0x60, 0x00, 0x10, 0)) + bytes(4)))
    rig.inject(t, Frame(ids.emcy_id(4), bytes((0x10, 0x23, 0x03))))
    rig.run_cycles(3)
    assert rejected(controller) - before == 2
    assert controller.master.ignored_total() - ignored_before == 1
    assert controller.stale_rods == stale_before + 1
    assert controller.phase == PHASE_RUN
    # the malformed EMCY was not taken: when drive 4 then stops, no code is named
    rig.drives[3].state = cia402.SWITCH_ON_DISABLED
    rig.run_cycles(1)
    assert controller.phase == PHASE_STOPPED
    assert "drive 4" in controller.stop_reason and "0x2310" not in controller.stop_reason
