"""Rules of `exohil check` that our sessions never exercise, on short synthetic traces.

Drive 1 alone (`Checker((1,))`); each trace starts with its boot-up, so that only the rule
under test can fire. Times in microseconds.
"""

import can
import pytest

from hostsim.check.engine import Checker


def _run(frames, end=None):
    checker = Checker((1,))
    for t, can_id, data in [(0, 0x701, "00")] + frames:
        message = can.Message(arbitration_id=can_id, data=bytes.fromhex(data), is_extended_id=False)
        checker.feed(t, message)
    checker.finish(end if end is not None else frames[-1][0])
    return {rule: n for rule, n in checker.findings.counts.items() if n}, checker.findings


SEGMENTED_UPLOAD = [
    (1000, 0x601, "4008100000000000"),  # upload 0x1008 (device name)
    (1200, 0x581, "4108100009000000"),  # segmented, 9 bytes
    (1400, 0x601, "6000000000000000"),  # segment, toggle 0
    (1600, 0x581, "0065786f68696c20"),  # 7 bytes, toggle 0
    (1800, 0x601, "7000000000000000"),  # segment, toggle 1
    (2000, 0x581, "1b64726976650000"),  # toggle 1, 2 bytes, last
]


def test_a_segmented_upload_passes():
    found, findings = _run(SEGMENTED_UPLOAD)
    assert found == {}
    assert findings.checks["SDO-SEGMENT"] == 4


def test_a_segment_with_the_wrong_toggle_is_sdo_segment():
    frames = list(SEGMENTED_UPLOAD)
    frames[4] = (1800, 0x601, "6000000000000000")  # toggle 0 again
    frames[5] = (2000, 0x581, "0b64726976650000")
    found, _ = _run(frames)
    assert found == {"SDO-SEGMENT": 1}


def test_an_abort_code_cia301_does_not_define_is_sdo_abort():
    found, _ = _run([(1000, 0x601, "4000100000000000"), (1200, 0x581, "8000100078563412")])
    assert found == {"SDO-ABORT": 1}


@pytest.mark.parametrize("answer_at", [60000, None])
def test_an_answer_after_the_sdo_timeout_or_none_is_sdo_timeout(answer_at):
    frames = [(1000, 0x601, "4000100000000000")]
    if answer_at is not None:
        frames.append((answer_at, 0x581, "4300100092010200"))
    found, _ = _run(frames, end=80000)
    assert found == {"SDO-TIMEOUT": 1}


def test_a_sync_counter_that_skips_is_sync_counter():
    frames = [
        (1000, 0x601, "2F19100005000000"),  # 0x1019 = 5: SYNC with a counter
        (1200, 0x581, "6019100000000000"),
    ]
    for k, counter in enumerate((1, 2, 3, 4, 5, 1, 3)):
        frames.append((3000 + 2000 * k, 0x080, f"{counter:02X}"))
    found, _ = _run(frames)
    assert found == {"SYNC-COUNTER": 1}


def test_a_sync_without_its_counter_byte_is_frame_dlc():
    frames = [(1000, 0x601, "2F19100005000000"), (1200, 0x581, "6019100000000000")]
    frames.append((3000, 0x080, ""))
    found, _ = _run(frames)
    assert found == {"FRAME-DLC": 1}


def _heartbeats(state, end):
    """Drive 1's heartbeats, every 100 ms (0x1017's default) after its boot-up at 0."""
    return [(t, 0x701, state) for t in range(100000, end, 100000)]


def _operational(statuswords):
    """NMT start, then cycles of SYNC, TPDO1 with the given statuswords, RPDO1 0x000F, and
    the drive's heartbeats. No set-up before the start: CTRL-SETUP fires once."""
    out = [(1000, 0x000, "0101")]
    t = 4000
    out += _heartbeats("05", t + 2000 * len(statuswords))
    for statusword in statuswords:
        out.append((t, 0x080, ""))
        status = statusword.to_bytes(2, "little").hex()
        out.append((t + 300, 0x181, status + "00100000" + "0000"))  # at 4096 inc, no force
        out.append((t + 800, 0x201, "0F000000"))
        t += 2000
    return sorted(out)


def test_a_fault_reaction_that_never_ends_is_402_fault_reaction():
    # OPERATION ENABLED, then FAULT REACTION ACTIVE (announced by EMCY) for 1 s
    frames = _operational([0x1237] * 3 + [0x021F] * 500)
    frames.append((10100, 0x081, "1000010700000000"))  # EMCY generic error, at the fault
    found, _ = _run(sorted(frames))
    assert found == {"402-FAULT-REACTION": 1, "CTRL-SETUP": 1}


def test_a_fault_without_emcy_is_emcy_fault():
    frames = _operational([0x1237] * 3 + [0x0208] * 5)
    found, _ = _run(frames)
    assert found == {"EMCY-FAULT": 1, "CTRL-SETUP": 1}


def test_a_controller_heartbeat_gap_beyond_the_consumer_time_is_hb_consumer():
    # 0x1016:1 = controller 0x10, 250 ms; the controller's heartbeats 100 ms apart, then
    # one of 300 ms (both rules see it: over the period, and over the consumer time)
    frames = [(1000, 0x601, "23161001FA001000"), (1200, 0x581, "6016100100000000")]
    frames += [(10000 + 100000 * k, 0x710, "05") for k in range(4)]
    frames.append((frames[-1][0] + 300000, 0x710, "05"))
    frames += _heartbeats("7F", frames[-1][0] + 1)
    found, _ = _run(sorted(frames))
    assert found == {"HB-CONSUMER": 1, "HB-PERIOD": 1}


def test_a_timestamp_that_goes_back_is_trace_order():
    found, _ = _run([(2000, 0x000, "8001"), (1500, 0x000, "8001")])
    assert found == {"TRACE-ORDER": 1}
