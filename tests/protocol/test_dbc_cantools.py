"""cantools reads protocol/exohil.dbc and decodes our frames to the values our codecs packed.

Third-party-client test (DESIGN.md section 9): the committed DBC is loaded by cantools
(strict: no overlapping signals); frames are built with protocol/'s own codecs (pdo, nmt,
emcy, sdo and the SDO server) and decoded by cantools, which must give back the same
numbers, scaled as the spec says.
"""

import math
from fractions import Fraction

import cantools
import pytest
from hypothesis import given
from hypothesis import strategies as st
from repo_paths import ROOT

from protocol import cia402, emcy, emcy_names, gen_dbc, ids, names, nmt, objects, od, pdo, sdo

DBC_PATH = ROOT / "protocol" / "exohil.dbc"
NODES = ids.DRIVE_NODE_IDS + (ids.CONTROLLER_NODE_ID,)


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(DBC_PATH))


def _expected_ids():
    out = {ids.NMT, ids.SYNC}
    for n in NODES:
        out |= {ids.emcy_id(n), ids.heartbeat_id(n)}
    for n in ids.DRIVE_NODE_IDS:
        out |= {layout.cob_id(n) for layout in pdo.LAYOUTS}
        out |= {ids.sdo_rx_id(n), ids.sdo_tx_id(n)}
    return out


def test_every_frame_of_the_contract_has_a_message(db):
    assert {m.frame_id for m in db.messages} == _expected_ids()
    assert all(not m.is_extended_frame for m in db.messages)
    assert db.buses[0].baudrate == 1000000
    assert "Generated" in db.buses[0].comment


def test_cantools_reads_back_everything_written(db):
    """cantools' dump of what it loaded is the committed file: nothing was dropped."""
    text = db.as_dbc_string(sort_signals=None, sort_attribute_signals=None)
    assert text.replace("\r\n", "\n") == DBC_PATH.read_text(encoding="ascii")


def _word(decoded, message, entry, start):
    """The 16-bit word rebuilt from the bit-field signals that cover it."""
    prefix = gen_dbc.signal_name(entry.name) + "_"
    fields = [s for s in message.signals if s.name.startswith(prefix)]
    assert sum(s.length for s in fields) == entry.bits
    word = 0
    for s in fields:
        assert start <= s.start and s.start + s.length <= start + entry.bits
        word |= decoded[s.name] << (s.start - start)
    return word


def _layout_values(layout):
    return st.tuples(*[st.integers(e.minimum, e.maximum) for e in objects.mapped_entries(layout)])


@pytest.mark.parametrize("layout", pdo.LAYOUTS, ids=[lay.name for lay in pdo.LAYOUTS])
def test_pdo_signals_carry_the_spec_scale_unit_and_range(db, layout):
    for n in ids.DRIVE_NODE_IDS:
        message = db.get_message_by_frame_id(layout.cob_id(n))
        assert message.length == layout.length
        for entry in objects.mapped_entries(layout):
            if entry.index in gen_dbc.WORD_BITS:
                continue
            s = message.get_signal_by_name(gen_dbc.signal_name(entry.name))
            scale = Fraction(entry.scale_num, entry.scale_den)
            assert s.scale == float(scale)
            assert s.offset == 0
            assert (s.unit or "") == entry.unit
            assert s.minimum == float(entry.minimum * scale)
            assert s.maximum == float(entry.maximum * scale)
            assert s.is_signed == objects.TYPE_INFO[entry.data_type][2]
            assert s.length == entry.bits


@pytest.mark.parametrize("layout", pdo.LAYOUTS, ids=[lay.name for lay in pdo.LAYOUTS])
@given(data=st.data())
def test_pdo_frames_decode_to_the_packed_physical_values(db, layout, data):
    node = data.draw(st.sampled_from(ids.DRIVE_NODE_IDS))
    values = data.draw(_layout_values(layout))
    frame = layout.pack(node, values)
    message = db.get_message_by_frame_id(frame.can_id)
    decoded = message.decode(frame.data, decode_choices=False)
    start = 0
    entries = objects.mapped_entries(layout)
    for entry, raw, (_i, _s, bits) in zip(entries, values, layout.mapping, strict=True):
        if entry.index in gen_dbc.WORD_BITS:
            assert _word(decoded, message, entry, start) == raw
        else:
            got = decoded[gen_dbc.signal_name(entry.name)]
            want = Fraction(raw) * Fraction(entry.scale_num, entry.scale_den)
            assert math.isclose(got, float(want), rel_tol=1e-12, abs_tol=0.0)
        start += bits
    assert message.encode(decoded, scaling=True, strict=False) == frame.data


@given(state_bits=st.sampled_from(sorted(cia402.STATE_STATUS_BITS.items())))
def test_statusword_state_bits_are_named(db, state_bits):
    state, bits = state_bits
    frame = pdo.pack_tpdo1(1, bits | cia402.SW_REMOTE, 0, 0)
    decoded = db.decode_message(frame.can_id, frame.data, decode_choices=False)
    assert decoded["Statusword_remote"] == 1
    assert decoded["Statusword_fault"] == (1 if bits & cia402.SW_FAULT else 0)
    assert decoded["Statusword_operation_enabled"] == (
        1 if bits & cia402.SW_OPERATION_ENABLED else 0
    )
    assert decoded["Statusword_switch_on_disabled"] == (
        1 if bits & cia402.SW_SWITCH_ON_DISABLED else 0
    )
    named = db.decode_message(frame.can_id, frame.data)
    quick_stop = "no quick stop" if bits & cia402.SW_QUICK_STOP else "quick stop active"
    assert str(named["Statusword_quick_stop"]) == quick_stop


@given(command=st.sampled_from(nmt.COMMANDS), node=st.integers(0, 127))
def test_nmt_commands_decode(db, command, node):
    frame = nmt.command_frame(command, node)
    decoded = db.decode_message(frame.can_id, frame.data, decode_choices=False)
    assert decoded == {"NMT_command": command, "NMT_node_id": node}
    named = db.decode_message(frame.can_id, frame.data)
    assert str(named["NMT_command"]) == names.NMT_COMMANDS[command][0]
    if node == 0:
        assert str(named["NMT_node_id"]) == "all nodes"


def test_sync_decodes_to_its_counter(db):
    assert db.decode_message(ids.SYNC, bytes((7,))) == {"Counter": 7}


@given(node=st.sampled_from(NODES), state=st.sampled_from(nmt.STATES))
def test_heartbeats_decode(db, node, state):
    frame = nmt.heartbeat_frame(node, state)
    decoded = db.decode_message(frame.can_id, frame.data)
    assert str(decoded["NMT_state"]) == nmt.STATE_NAMES[state]
    raw = db.decode_message(frame.can_id, frame.data, decode_choices=False)
    assert raw == {"NMT_state": state} and nmt.parse_heartbeat(frame) == state


@given(
    node=st.sampled_from(NODES),
    code_row=st.sampled_from(emcy_names.CODES),
    register=st.integers(0, 255),
    state=st.sampled_from(sorted(s for s in cia402.STATE_NAMES if s >= 0)),
)
def test_emcy_frames_decode(db, node, code_row, register, state):
    code, name, source, _bits, _reaction = code_row
    frame = emcy.emcy_frame(node, code, register, state)
    decoded = db.decode_message(frame.can_id, frame.data, decode_choices=False)
    assert decoded == {
        "Error_code": code,
        "Error_register": register,
        "CiA402_state": state,
        "Manufacturer_reserved": 0,
    }
    named = db.decode_message(frame.can_id, frame.data)
    assert str(named["CiA402_state"]) == cia402.STATE_NAMES[state]
    sender = emcy.SOURCE_CONTROLLER if node == ids.CONTROLLER_NODE_ID else emcy.SOURCE_DRIVE
    if source == sender or code == emcy.NO_ERROR:
        assert str(named["Error_code"]) == name


def _in_range(entry):
    return st.integers(entry.minimum, entry.maximum)


ENTRIES = tuple(objects.ENTRIES)


def _check_sdo(db, frame):
    decoded = db.decode_message(frame.can_id, frame.data, decode_choices=False)
    data = frame.data
    assert decoded["SDO_command"] == data[0]
    assert decoded["SDO_index"] == data[1] | (data[2] << 8)
    assert decoded["SDO_subindex"] == data[3]
    tail = int.from_bytes(data[4:8], "little")
    if data[0] == sdo.CS_ABORT:
        assert decoded["SDO_abort_code"] == tail
        named = db.decode_message(frame.can_id, frame.data)
        assert str(named["SDO_abort_code"]) == sdo.ABORT_TEXT[tail]
    elif data[0] & sdo.FLAG_EXPEDITED and data[0] & 0xE0 in (
        sdo.CS_DOWNLOAD_REQUEST,
        sdo.CS_UPLOAD_RESPONSE,
    ):
        assert decoded["SDO_data"] == tail
    else:
        assert decoded["SDO_bytes4_7"] == tail
    return decoded


@given(data=st.data())
def test_sdo_exchanges_decode(db, data):
    """Requests built with sdo.py and the SDO server's responses (data, confirm or abort)."""
    node = data.draw(st.sampled_from(ids.DRIVE_NODE_IDS))
    entry = data.draw(st.sampled_from(ENTRIES))
    dictionary = od.ObjectDictionary(node)
    mask = (1 << entry.bits) - 1
    if data.draw(st.booleans()):
        value = data.draw(_in_range(entry))
        request = sdo.download_request(
            node, entry.index, entry.subindex, od.encode(entry.index, entry.subindex, value)
        )
        carried = request
    else:
        value = entry.default_for(node)
        request = sdo.upload_request(node, entry.index, entry.subindex)
        carried = None
    response = sdo.serve(dictionary, request, node)
    if carried is None and response.data[0] != sdo.CS_ABORT:
        carried = response
    for frame in (request, response):
        decoded = _check_sdo(db, frame)
        named = db.decode_message(frame.can_id, frame.data)
        assert str(named["SDO_index"]).startswith("0x%04X " % entry.index)
        if frame is carried:
            assert decoded["SDO_data"] == value & mask


@given(
    node=st.sampled_from(ids.DRIVE_NODE_IDS),
    request=st.booleans(),
    payload=st.binary(min_size=8, max_size=8),
)
def test_any_sdo_frame_decodes(db, node, request, payload):
    """Every command specifier selects a multiplexer branch: cantools never raises."""
    can_id = ids.sdo_rx_id(node) if request else ids.sdo_tx_id(node)
    decoded = db.decode_message(can_id, payload, decode_choices=False)
    assert decoded["SDO_command"] == payload[0]
    assert len([k for k in decoded if k in ("SDO_data", "SDO_abort_code", "SDO_bytes4_7")]) == 1
