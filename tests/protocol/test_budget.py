"""The bus budget (protocol/budget.py) and `exohil budget` (hostsim/cli/budget.py).

Classic figures against protocol/busload.py and DESIGN.md section 4; CAN FD against a hand
count and against real bit streams; the CLI's exit status, JSON keys and usage errors;
and the budget against what the lockstep bus actually measures.
"""

import json
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hostsim.cli import budget as cli_budget
from hostsim.cli.main import OneLineParser, UsageError
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import rod_exercise
from protocol import budget, busload, ids, objects, pdo

CYCLE_FRAMES = ("SYNC", "RPDO1", "TPDO1", "TPDO2", "heartbeat")
IDLE_FRAMES = ("EMCY", "SDO rx", "SDO tx", "NMT")


# -- classic CAN ------------------------------------------------------------------------


def test_classic_frame_bits_are_busload_formulas_and_sizes_come_from_the_spec():
    r = budget.bus_budget()
    assert [f.name for f in r.frames] == list(CYCLE_FRAMES + IDLE_FRAMES)
    sizes = {f.name: f.data_bytes for f in r.frames}
    assert sizes["SYNC"] == 1  # the counter (contract.SYNC_COUNTER_OVERFLOW)
    assert sizes["RPDO1"] == pdo.RPDO1.length == 4
    assert sizes["TPDO1"] == pdo.TPDO1.length == 8
    assert sizes["TPDO2"] == pdo.TPDO2.length == 8
    assert sizes["heartbeat"] == 1
    for f in r.frames:
        assert f.bits_nominal == busload.frame_bits_nominal(f.data_bytes)
        assert f.bits_worst == busload.frame_bits_worst_case(f.data_bytes)
        assert f.bits_worst == 55 + 10 * f.data_bytes  # DESIGN.md: 55 + 10n
        assert f.data_phase_bits_nominal == f.data_phase_bits_worst == 0
        assert f.time_us_worst == f.bits_worst  # 1 bit = 1 us at 1 Mbit/s


def test_frames_per_cycle_follow_transmission_types_and_heartbeat_period():
    r = budget.bus_budget(rate_hz=500)
    n = {f.name: f.frames_per_cycle for f in r.frames}
    drives = len(ids.DRIVE_NODE_IDS)
    assert n["SYNC"] == 1
    assert n["RPDO1"] == n["TPDO1"] == drives
    assert n["TPDO2"] == Fraction(drives, objects.TPDO2_EVERY_N_SYNC) == Fraction(2, 5)
    # 5 nodes (4 drives + controller) every 100 ms, 2 ms cycle
    assert n["heartbeat"] == Fraction(5 * 2000, 100_000)
    assert all(n[name] == 0 for name in IDLE_FRAMES)
    assert r.frame("heartbeat").cob_ids == (0x701, 0x702, 0x703, 0x704, 0x710)
    # at 1 kHz everything synchronous stays per cycle; heartbeats halve per cycle
    n1k = {f.name: f.frames_per_cycle for f in budget.bus_budget(rate_hz=1000).frames}
    assert n1k["TPDO2"] == n["TPDO2"] and n1k["heartbeat"] == n["heartbeat"] / 2


def test_the_budget_follows_the_spec_when_it_changes(monkeypatch):
    monkeypatch.setattr(objects.entry(0x1801, 2), "default", 5)  # TPDO2 every 5th SYNC
    monkeypatch.setattr(objects.entry(0x1017), "default", 50)  # heartbeat 50 ms
    r = budget.bus_budget()
    assert r.frame("TPDO2").frames_per_cycle == Fraction(4, 5)
    assert r.frame("heartbeat").frames_per_cycle == Fraction(5 * 2000, 50_000)
    assert r.heartbeat_ms == 50
    monkeypatch.setattr(objects.entry(0x1801, 2), "default", 254)  # event, no inhibit
    with pytest.raises(ValueError, match="no bound"):
        budget.bus_budget()
    monkeypatch.setattr(objects.entry(0x1801, 3), "default", 40)  # inhibit 4 ms
    assert budget.bus_budget().frame("TPDO2").frames_per_cycle == 4 * Fraction(2000, 4000)


def test_sync_counter_adds_a_byte():
    r = budget.bus_budget(sync_counter=True)
    assert r.frame("SYNC").data_bytes == 1
    assert (r.frame("SYNC").bits_nominal, r.frame("SYNC").bits_worst) == (55, 65)
    assert r.sync_counter is True and budget.bus_budget().sync_counter is True  # the contract's
    assert budget.bus_budget(sync_counter=False).frame("SYNC").data_bytes == 0


def test_500hz_classic_matches_design_and_is_under_60_percent():
    r = budget.bus_budget(rate_hz=500, bitrate=1_000_000)
    # DESIGN.md: 55 + 4 x 95 + 4 x 135 + 54 (TPDO2 share) = 1029, "about 1030", plus the
    # heartbeats: 5 x 65 bits / 50 cycles = 6.5, plus the SYNC counter's byte (10 bits)
    assert r.bits_per_cycle_worst == 65 + 4 * 95 + 4 * 135 + Fraction(4 * 135, 10) + Fraction(
        5 * 65, 50
    )
    assert float(r.bits_per_cycle_worst) == 1045.5
    assert float(r.bits_per_cycle_nominal) == 55 + 4 * 79 + 4 * 111 + 44.4 + 5.5
    assert r.load_pct_worst == pytest.approx(52.275)
    assert r.load_pct_nominal == pytest.approx(43.245)
    assert r.margin_pct == pytest.approx(60 - 52.275)
    v = budget.check(r)
    assert v.ok and not r.over_limit
    assert "52.3 %" in v.message and "\n" not in v.message


def test_1khz_classic_is_over_100_percent_and_refused():
    r = budget.bus_budget(rate_hz=1000)
    assert r.load_pct_worst > 100
    v = budget.check(r)
    assert not v.ok and r.over_limit and v.margin_pct < 0
    assert "exceeds the 60 % limit" in v.message


def test_check_uses_worst_case_and_its_limit():
    r = budget.bus_budget()
    assert budget.check(r, 53).ok
    assert not budget.check(r, 52).ok  # the nominal 43.2 % would pass: worst case decides
    assert budget.check(r, r.load_pct_worst).ok  # equal to the limit is not over it
    assert budget.bus_budget(limit_pct=50).over_limit


def test_half_the_bitrate_doubles_the_load():
    a = budget.bus_budget(bitrate=1_000_000)
    b = budget.bus_budget(bitrate=500_000)
    assert b.load_pct_worst == pytest.approx(2 * a.load_pct_worst)
    assert b.bits_per_cycle_worst == a.bits_per_cycle_worst


def _payloads(heartbeat_state=0x05):
    return {
        "SYNC": b"\x07",  # the SYNC counter (contract.SYNC_COUNTER_OVERFLOW)
        "RPDO1": bytes(4),
        "TPDO1": bytes(8),
        "TPDO2": bytes(range(8)),
        "heartbeat": bytes((heartbeat_state,)),
    }


def test_exact_bits_per_cycle_count_each_producer_with_its_content():
    r = budget.bus_budget()
    payloads = _payloads()
    by_hand = busload.frame_bits(ids.SYNC, b"\x07")
    for n in ids.DRIVE_NODE_IDS:
        by_hand += busload.frame_bits(pdo.RPDO1.cob_id(n), bytes(4))
        by_hand += busload.frame_bits(pdo.TPDO1.cob_id(n), bytes(8))
        by_hand += Fraction(busload.frame_bits(pdo.TPDO2.cob_id(n), bytes(range(8))), 10)
    for n in ids.DRIVE_NODE_IDS + (ids.CONTROLLER_NODE_ID,):
        by_hand += Fraction(busload.frame_bits(ids.heartbeat_id(n), b"\x05"), 50)
    exact = budget.exact_bits_per_cycle(r, payloads)
    assert exact == by_hand
    assert r.bits_per_cycle_nominal < exact < r.bits_per_cycle_worst
    # the content's stuff bits count: another heartbeat state, another total
    assert budget.exact_bits_per_cycle(r, _payloads(0x7F)) != exact
    # loads as exact fractions agree with the float figures
    assert float(r.load_pct_of(r.bits_time_us(r.bits_per_cycle_worst))) == r.load_pct_worst
    with pytest.raises(ValueError, match="TPDO1 carries 8 bytes, not 7"):
        budget.exact_bits_per_cycle(r, dict(payloads, TPDO1=bytes(7)))
    with pytest.raises(KeyError):
        budget.exact_bits_per_cycle(r, {"SYNC": b"\x07"})
    with pytest.raises(ValueError, match="classic"):
        budget.exact_bits_per_cycle(budget.bus_budget(fd=True, data_bitrate=2_000_000), payloads)


def test_the_protocol_document_quotes_the_budget(monkeypatch):
    from protocol import gen_doc

    def sentence():
        text = gen_doc.doc_text()
        return [line for line in text.splitlines() if line.startswith("Average load")][0]

    worst = budget.bus_budget().bits_per_cycle_worst
    assert "worst-case stuffing %s bits" % gen_doc.decimal(worst, 1) in sentence()
    assert "1045.5 bits = ~52.3 %" in sentence()
    # the document follows the budget's frames per cycle, not arithmetic of its own
    monkeypatch.setattr(objects.entry(0x1017), "default", 50)
    changed = budget.bus_budget().bits_per_cycle_worst
    assert changed == worst + Fraction(5 * 65, 50)
    assert "5 heartbeats every 50 ms" in sentence()
    assert "worst-case stuffing %s bits" % gen_doc.decimal(changed, 1) in sentence()


# -- CAN FD -----------------------------------------------------------------------------


def test_fd_frame_bits_by_hand_for_4_bytes():
    # RPDO1 as an FD frame with bit-rate switch, 4 data bytes, counted field by field:
    arbitration = 1 + 11 + 1 + 1 + 1 + 1 + 1  # SOF, id, RRS, IDE, FDF, res, BRS = 17
    tail = 1 + 1 + 7 + 3  # ACK slot, ACK delimiter, EOF, intermission = 12
    # ESI, DLC, data, stuff count, CRC-17, fixed stuff bits (before the stuff count and after
    # bits 4, 8, 12, 16, 20 of the 21-bit field), CRC delimiter
    data_phase = 1 + 4 + 32 + 4 + 17 + 6 + 1  # = 65
    # dynamic stuffing SOF..data: 17 + 5 + 32 = 54 bits -> at most (54 - 1) // 4 = 13 stuff
    # bits, of which at most 3 before BRS (after bits 5, 9 and 13 of SOF..res)
    b = budget.fd_frame_bits(4)
    assert (b.arbitration_nominal, b.data_phase_nominal) == (arbitration + tail, data_phase)
    assert (b.arbitration_worst, b.data_phase_worst) == (29 + 3, 65 + 10)
    r = budget.bus_budget(rate_hz=1000, fd=True, data_bitrate=5_000_000)
    f = r.frame("RPDO1")
    assert f.time_us_nominal == 29 + Fraction(65, 5)  # 42 us
    assert f.time_us_worst == 32 + Fraction(75, 5)  # 47 us
    assert f.data_bytes == f.wire_data_bytes == 4  # payload size kept


def test_fd_crc_and_fixed_stuff_bits_by_payload_size():
    assert [budget.fd_crc_bits(n) for n in (0, 8, 16, 20, 64)] == [17, 17, 17, 21, 21]
    assert budget.fd_fixed_stuff_bits(8) == 6 and budget.fd_fixed_stuff_bits(20) == 7
    # 20 bytes: ESI + DLC 5, data 160, stuff count 4, CRC-21, 7 fixed stuff bits, delimiter
    assert budget.fd_frame_bits(20).data_phase_nominal == 5 + 160 + 4 + 21 + 7 + 1
    assert budget.fd_data_length(9) == 12 and budget.fd_frame_bits(9).data_bytes == 12
    with pytest.raises(ValueError):
        budget.fd_data_length(65)


_FD_DLC = {n: i for i, n in enumerate(budget.FD_DATA_LENGTHS)}


def _bits(value, width):
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def _stuff_positions(stream):
    """Indices i of the unstuffed stream after which a dynamic stuff bit is sent."""
    out = []
    run_bit, run = None, 0
    for i, b in enumerate(stream):
        if b == run_bit:
            run += 1
        else:
            run_bit, run = b, 1
        if run == 5:
            out.append(i)
            run_bit, run = 1 - b, 1
    return out


@given(
    st.integers(0, 0x7FF),
    st.sampled_from(budget.FD_DATA_LENGTHS[:11]).flatmap(
        lambda n: st.binary(min_size=n, max_size=n)
    ),
    st.integers(0, 1),
)
def test_fd_dynamic_stuff_bits_of_real_streams_stay_within_the_bound(can_id, data, esi):
    n = len(data)
    # SOF, id, RRS, IDE, FDF (recessive), res, BRS (recessive) | ESI, DLC, data
    head = [0] + _bits(can_id, 11) + [0, 0, 1, 0, 1]
    stream = head + [esi] + _bits(_FD_DLC[n], 4) + [b for x in data for b in _bits(x, 8)]
    positions = _stuff_positions(stream)
    before_brs = sum(1 for i in positions if i < 16)  # sent before BRS: nominal bitrate
    b = budget.fd_frame_bits(n)
    assert before_brs <= b.arbitration_worst - b.arbitration_nominal
    assert len(positions) <= b.worst - b.nominal


def test_fd_makes_1khz_possible_at_5_mbit_but_not_at_2():
    r5 = budget.bus_budget(rate_hz=1000, bitrate=1_000_000, fd=True, data_bitrate=5_000_000)
    assert r5.load_pct_worst == pytest.approx(47.305)
    assert budget.check(r5).ok
    r2 = budget.bus_budget(rate_hz=1000, fd=True, data_bitrate=2_000_000)
    assert not budget.check(r2).ok
    assert r2.load_pct_worst == pytest.approx(72.9025)
    # FD without a faster data phase costs more than classic: the FD header is longer
    same = budget.bus_budget(fd=True, data_bitrate=1_000_000)
    assert same.load_pct_worst > budget.bus_budget().load_pct_worst


def test_bus_budget_refuses_nonsense():
    bad = [
        {"rate_hz": 0},
        {"rate_hz": -500},
        {"rate_hz": float("nan")},
        {"bitrate": 0},
        {"data_bitrate": 5_000_000},  # without fd
        {"fd": True},  # without a data bitrate
        {"fd": True, "data_bitrate": 500_000},  # below the nominal bitrate
        {"limit_pct": 0},
        {"limit_pct": 101},
    ]
    for kwargs in bad:
        with pytest.raises(ValueError):
            budget.bus_budget(**kwargs)


# -- the CLI ----------------------------------------------------------------------------


def _parser():
    p = OneLineParser(prog="exohil")
    sub = p.add_subparsers(dest="command", parser_class=OneLineParser)
    cli_budget.register(sub)
    return p


def _run(argv, capsys):
    args = _parser().parse_args(["budget", *argv])
    rc = args.func(args)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


TOP_KEYS = {
    "rate_hz",
    "cycle_us",
    "bitrate",
    "fd",
    "data_bitrate",
    "limit_pct",
    "sync_counter",
    "heartbeat_ms",
    "frames",
    "totals",
    "load_pct_nominal",
    "load_pct_worst",
    "margin_pct",
    "over_limit",
}
FRAME_KEYS = {
    "name",
    "cob_ids",
    "data_bytes",
    "wire_data_bytes",
    "frames_per_cycle",
    "origin",
    "bits_nominal",
    "bits_worst",
    "arbitration_bits_nominal",
    "arbitration_bits_worst",
    "data_phase_bits_nominal",
    "data_phase_bits_worst",
    "time_us_nominal",
    "time_us_worst",
    "bits_per_cycle_nominal",
    "bits_per_cycle_worst",
    "time_us_per_cycle_nominal",
    "time_us_per_cycle_worst",
}
TOTAL_KEYS = {
    "frames_per_cycle",
    "bits_per_cycle_nominal",
    "bits_per_cycle_worst",
    "time_us_per_cycle_nominal",
    "time_us_per_cycle_worst",
}


def test_cli_json_has_stable_keys(capsys):
    rc, out, err = _run(["--json"], capsys)
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert set(d) == TOP_KEYS
    assert set(d["totals"]) == TOTAL_KEYS
    assert all(set(f) == FRAME_KEYS for f in d["frames"])
    assert d["rate_hz"] == 500 and d["cycle_us"] == 2000 and d["fd"] is False
    assert d["data_bitrate"] is None and d["over_limit"] is False
    assert d["load_pct_worst"] == pytest.approx(52.275)
    tpdo1 = next(f for f in d["frames"] if f["name"] == "TPDO1")
    assert tpdo1["cob_ids"] == [0x181, 0x182, 0x183, 0x184]
    assert (tpdo1["bits_nominal"], tpdo1["bits_worst"], tpdo1["frames_per_cycle"]) == (111, 135, 4)


def test_cli_text_table(capsys):
    rc, out, err = _run([], capsys)
    assert rc == 0 and err == ""
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.strip()}
    assert rows["TPDO1"][1:5] == ["0x181-0x184", "8", "111", "135"]
    assert rows["heartbeat"][1] == "0x701-0x704,0x710"
    assert rows["total"][1:4] == ["9.500", "864.9", "1045.5"]
    assert "load: 43.2 % nominal, 52.3 % worst case; limit 60 %, margin 7.7 points (ok)" in out


def test_cli_refuses_1khz_classic_with_exit_1_and_one_line(capsys):
    rc, out, err = _run(["--rate", "1000"], capsys)
    assert rc == cli_budget.EXIT_OVER_LIMIT == 1
    assert err.count("\n") == 1 and err.startswith("exohil: budget refused: ")
    assert "104.2 %" in err and "60 % limit" in err
    assert "TPDO1" in out and "OVER THE LIMIT" in out  # the table is printed anyway
    rc, out, err = _run(["--rate", "1000", "--json"], capsys)
    assert rc == 1 and json.loads(out)["over_limit"] is True and err.count("\n") == 1


def test_cli_fd_makes_1khz_pass(capsys):
    argv = ["--rate", "1000", "--fd", "--data-bitrate", "5000000", "--json"]
    rc, out, err = _run(argv, capsys)
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert d["fd"] is True and d["data_bitrate"] == 5_000_000
    assert d["load_pct_worst"] == pytest.approx(47.305)
    tpdo1 = next(f for f in d["frames"] if f["name"] == "TPDO1")
    assert tpdo1["arbitration_bits_worst"] == 32 and tpdo1["data_phase_bits_worst"] == 115
    rc, out, _ = _run(["--rate", "1000", "--fd", "--data-bitrate", "5000000"], capsys)
    assert rc == 0 and "32+115" in out and "CAN FD 1000/5000 kbit/s" in out


def test_cli_limit_option(capsys):
    rc, _, err = _run(["--limit", "50"], capsys)
    assert rc == 1 and "50 % limit" in err
    rc, _, err = _run(["--limit", "53"], capsys)
    assert rc == 0 and err == ""


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--rate", "-500"], "positive"),
        (["--rate", "0"], "positive"),
        (["--rate", "nan"], "positive"),
        (["--rate", "fast"], "number of Hz"),
        (["--rate", "1e-320"], "below 0.001 Hz"),  # positive, but 1 / rate overflows a float
        (["--rate", "inf"], "positive"),
        (["--limit", "1e-320"], "below"),
        (["--bitrate", "2000000"], "bitrate"),
        (["--bitrate", "1e6"], "integer"),
        (["--limit", "0"], "limit"),
        (["--limit", "150"], "limit"),
        (["--data-bitrate", "0", "--fd"], "data bitrate"),
    ],
)
def test_cli_bad_values_are_usage_errors(argv, fragment):
    with pytest.raises(UsageError, match=fragment) as exc:
        _parser().parse_args(["budget", *argv])
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--data-bitrate", "5000000"], "add --fd"),
        (["--fd"], "needs --data-bitrate"),
        (["--fd", "--data-bitrate", "500000"], "below the nominal bitrate"),
        (["--fd", "--bitrate", "500000", "--data-bitrate", "250000"], "below"),
    ],
)
def test_cli_inconsistent_options_are_usage_errors(argv, fragment, capsys):
    args = _parser().parse_args(["budget", *argv])
    with pytest.raises(UsageError, match=fragment) as exc:
        args.func(args)
    assert "\n" not in str(exc.value)
    assert capsys.readouterr().out == ""  # nothing printed before the error


# -- agreement with the lockstep bus ----------------------------------------------------

# The lockstep bus counts the real stuff bits of every frame. Measured over 400 cycles of
# the default scenario from the first SYNC after 0.1 s (seed 0; seeds 0..3 and a 10 s run
# agree to 0.01 %): 913.6 bits per 2 ms cycle against 856.9 nominal and 1035.5 worst case,
# i.e. 6.6 % above the no-stuff figure. The bound, 8 %, leaves 1.4 points for content changes.
STUFF_TOLERANCE = 0.08
WINDOW_AFTER_US = 100_000  # boot (boot-up, SDO configuration, NMT, enable) is long over
WINDOW_CYCLES = 400  # 0.8 s: a whole number of heartbeat periods and of TPDO2 periods


def test_budget_agrees_with_the_lockstep_measurement():
    runner = LockstepRunner(rod_exercise(), RunConfig(duration_s=1.0))
    delivered = []
    runner.add_listener(
        lambda f, t, _s: delivered.append((t, f.can_id, busload.frame_bits(f.can_id, f.data)))
    )
    result = runner.run().as_dict()
    stats = runner.bus.stats
    # the listener's count is the bus's own
    assert sum(bits for _t, _id, bits in delivered) == stats.busy_bits
    assert len(delivered) == stats.frames

    # a window of whole cycles, SYNC to SYNC: each cycle's frames are in by its next SYNC
    syncs = [t for t, can_id, _b in delivered if can_id == ids.SYNC and t >= WINDOW_AFTER_US]
    t0, t1 = syncs[0], syncs[WINDOW_CYCLES]
    assert t1 - t0 == WINDOW_CYCLES * 2000
    window = [(can_id, bits) for t, can_id, bits in delivered if t0 <= t < t1]
    b = budget.bus_budget(rate_hz=500, bitrate=result["bus"]["bitrate"])

    # every frame type appears exactly as often as the budget says, and nothing else
    for f in b.frames:
        for can_id in f.cob_ids:
            n = sum(1 for i, _b in window if i == can_id)
            assert n == f.frames_per_cycle / len(f.cob_ids) * WINDOW_CYCLES, f.name
    assert len(window) == b.frames_per_cycle * WINDOW_CYCLES

    # steady state: nominal < measured < worst, and within 8 % of nominal
    measured_pct = 100 * sum(bits for _i, bits in window) / (t1 - t0)  # 1 bit = 1 us
    assert b.load_pct_nominal < measured_pct < b.load_pct_worst
    assert measured_pct <= b.load_pct_nominal * (1 + STUFF_TOLERANCE)

    # the whole run (what `exohil run` reports) includes the boot, whose cycles carry no
    # PDOs, so the lower bound is the nominal budget over the cycles that ran
    whole = result["bus"]["load_pct"]
    ran = result["cycles"] / 500
    assert 0.9 < ran < 1
    assert b.load_pct_nominal * ran < whole < b.load_pct_worst
    assert whole <= b.load_pct_nominal * (1 + STUFF_TOLERANCE)
