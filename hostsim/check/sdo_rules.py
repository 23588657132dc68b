"""SDO rules (CiA 301): request/response pairing, segmented transfers, timeouts, abort codes.

One transfer at a time per server (CiA 301's default SDO channel): a request opens it, the
server's response closes it (or moves a segmented transfer on). Expedited and segmented
transfers are followed; block transfers (ccs 5, 6) are passed over unchecked, as neither
side of the exohil contract uses them. A transfer that completes is handed on to the
listeners (the set-up rule, the parameters the other rules read):
`listener(t_us, node_id, kind, index, subindex, data, abort_code)` with kind "upload" or
"download" and the value's little-endian bytes. Times in microseconds; the timeout is the
controller's (protocol/contract.py SDO_TIMEOUT_US).
"""

import struct

from hostsim.check import context as ctx
from protocol import contract, objects, sdo

# CiA 301 abort codes beyond those the exohil drive sends (protocol/sdo.py has those)
_CIA301_MORE_ABORTS = (
    0x05040002,  # invalid block size
    0x05040003,  # invalid sequence number
    0x05040004,  # CRC error
    0x05040005,  # out of memory
    0x06040041,  # object cannot be mapped to the PDO
    0x06040042,  # mapped objects would exceed the PDO length
    0x06040043,  # general parameter incompatibility
    0x06040047,  # general internal incompatibility in the device
    0x06060000,  # access failed due to a hardware error
    0x060A0023,  # resource not available: SDO connection
    0x08000020,  # data cannot be transferred or stored to the application
    0x08000021,  # ... because of local control
    0x08000023,  # object dictionary dynamic generation failed, or no dictionary
    0x08000024,  # no data available
)
ABORT_CODES = frozenset(code for code, _text in sdo.ABORT_CODES) | frozenset(_CIA301_MORE_ABORTS)

# client command specifiers (bits 5-7 of byte 0)
CCS_DOWNLOAD_SEGMENT = 0
CCS_INITIATE_DOWNLOAD = 1
CCS_INITIATE_UPLOAD = 2
CCS_UPLOAD_SEGMENT = 3
CCS_ABORT = 4
CCS_BLOCK = (5, 6)
# server command specifiers
SCS_UPLOAD_SEGMENT = 0
SCS_DOWNLOAD_SEGMENT = 1
SCS_INITIATE_UPLOAD = 2
SCS_INITIATE_DOWNLOAD = 3
SCS_ABORT = 4

# the response each request expects
_ANSWERS = {
    CCS_DOWNLOAD_SEGMENT: SCS_DOWNLOAD_SEGMENT,
    CCS_INITIATE_DOWNLOAD: SCS_INITIATE_DOWNLOAD,
    CCS_INITIATE_UPLOAD: SCS_INITIATE_UPLOAD,
    CCS_UPLOAD_SEGMENT: SCS_UPLOAD_SEGMENT,
}
_NAMES = {0: "download segment", 1: "download", 2: "upload", 3: "upload segment", 4: "abort"}

_SEGMENT_LIMIT = 64  # bytes of a segmented value kept for the listeners (the rest counted)


class _Server:
    __slots__ = ("request", "segmented", "toggle", "index", "subindex", "value")

    def __init__(self):
        self.request = None  # (t, ccs, index, subindex, toggle, data) outstanding
        self.segmented = None  # "download" / "upload" while a segmented transfer runs
        self.toggle = 0
        self.index = 0
        self.subindex = 0
        self.value = b""


def _expedited_value(data: bytes) -> bytes:
    command = data[0]
    n = 4 - ((command >> 2) & 3) if command & sdo.FLAG_SIZE else 4
    return bytes(data[4 : 4 + n])


class SdoRules:
    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network
        self.servers = {n: _Server() for n in network.drives}
        self.listeners = []

    # -- client to server ------------------------------------------------------------------
    def request(self, t, can_id, node_id, data):
        server = self.servers[node_id]
        ccs = data[0] >> 5
        index, subindex = struct.unpack_from("<HB", data, 1)
        if ccs in CCS_BLOCK:
            server.request = server.segmented = None
            return
        if ccs == CCS_ABORT:
            self._abort_code(t, can_id, data)
            if server.request is not None:
                self._timed_out(t, can_id, server, "the client aborted it")
            server.request = server.segmented = None
            return
        self.f.check("SDO-PAIR")
        if server.request is not None and not self._timed_out(
            t, can_id, server, "a new request came"
        ):
            self.f.violate(
                t,
                "SDO-PAIR",
                can_id,
                f"no request while the {_NAMES[server.request[1]]} of "
                f"0x{server.request[2]:04X}:{server.request[3]} is unanswered",
                f"{_NAMES.get(ccs, 'ccs %d' % ccs)} request",
            )
        if ccs not in _ANSWERS:
            self.f.violate(
                t, "SDO-PAIR", can_id, "a client command specifier of CiA 301", f"ccs {ccs}"
            )
            server.request = None
            return
        toggle = (data[0] >> 4) & 1
        if ccs in (CCS_DOWNLOAD_SEGMENT, CCS_UPLOAD_SEGMENT):
            self.f.check("SDO-SEGMENT")
            wanted = "download" if ccs == CCS_DOWNLOAD_SEGMENT else "upload"
            if server.segmented != wanted:
                self.f.violate(
                    t,
                    "SDO-SEGMENT",
                    can_id,
                    f"a {_NAMES[ccs]} only inside a segmented {wanted}",
                    "no such transfer open",
                )
            elif toggle != server.toggle:
                self.f.violate(
                    t,
                    "SDO-SEGMENT",
                    can_id,
                    f"toggle bit {server.toggle}",
                    f"toggle bit {toggle}",
                )
            index, subindex = server.index, server.subindex
        else:
            server.segmented = None
        server.request = (t, ccs, index, subindex, toggle, bytes(data))

    # -- server to client ------------------------------------------------------------------
    def response(self, t, can_id, node_id, data):
        server = self.servers[node_id]
        scs = data[0] >> 5
        index, subindex = struct.unpack_from("<HB", data, 1)
        if scs in CCS_BLOCK:
            return
        if scs == SCS_ABORT:
            self._abort_code(t, can_id, data)
        self.f.check("SDO-PAIR")
        request = server.request
        if request is None:
            self.f.violate(
                t,
                "SDO-PAIR",
                can_id,
                "a response only to an outstanding request",
                f"{self._response_name(scs)} of 0x{index:04X}:{subindex}, nothing asked",
            )
            return
        t_req, ccs, r_index, r_subindex, toggle, r_data = request
        server.request = None
        self._timed_out(t, can_id, server, "answered late", t_req)
        initiate = ccs in (CCS_INITIATE_DOWNLOAD, CCS_INITIATE_UPLOAD)
        if scs == SCS_ABORT:
            server.segmented = None
            if initiate and (index, subindex) != (r_index, r_subindex):
                self._mismatch(t, can_id, request, f"abort of 0x{index:04X}:{subindex}")
            elif initiate:
                code = struct.unpack_from("<I", data, 4)[0]
                kind = "download" if ccs == CCS_INITIATE_DOWNLOAD else "upload"
                self._done(t, node_id, kind, index, subindex, b"", code)
            return
        if scs != _ANSWERS[ccs]:
            server.segmented = None
            self._mismatch(t, can_id, request, self._response_name(scs))
            return
        if initiate and (index, subindex) != (r_index, r_subindex):
            server.segmented = None
            self._mismatch(t, can_id, request, f"a response for 0x{index:04X}:{subindex}")
            return
        if ccs == CCS_INITIATE_DOWNLOAD:
            if r_data[0] & sdo.FLAG_EXPEDITED:
                self._done(t, node_id, "download", index, subindex, _expedited_value(r_data), 0)
            else:
                self._open(server, "download", index, subindex)
        elif ccs == CCS_INITIATE_UPLOAD:
            if data[0] & sdo.FLAG_EXPEDITED:
                self._done(t, node_id, "upload", index, subindex, _expedited_value(data), 0)
            else:
                self._open(server, "upload", index, subindex)
        else:
            self._segment_answer(t, can_id, node_id, server, ccs, toggle, r_data, data)

    def _segment_answer(self, t, can_id, node_id, server, ccs, toggle, r_data, data):
        self.f.check("SDO-SEGMENT")
        if (data[0] >> 4) & 1 != toggle:
            self.f.violate(
                t,
                "SDO-SEGMENT",
                can_id,
                f"the segment response with the request's toggle bit {toggle}",
                f"toggle bit {(data[0] >> 4) & 1}",
            )
        segment = data if ccs == CCS_UPLOAD_SEGMENT else r_data
        n = 7 - ((segment[0] >> 1) & 7)
        if len(server.value) < _SEGMENT_LIMIT:
            server.value += bytes(segment[1 : 1 + n])
        server.toggle ^= 1
        if segment[0] & 1:  # c: the last segment
            kind = server.segmented
            server.segmented = None
            if kind is not None:
                self._done(t, node_id, kind, server.index, server.subindex, server.value, 0)

    # -- helpers ---------------------------------------------------------------------------
    def _open(self, server, kind, index, subindex):
        server.segmented = kind
        server.toggle = 0
        server.index, server.subindex = index, subindex
        server.value = b""

    def _done(self, t, node_id, kind, index, subindex, value, abort_code):
        if kind == "download" and not abort_code:
            entry = objects.entry(index, subindex)
            number = int.from_bytes(value, "little")
            if entry is not None and entry.minimum < 0 and len(value) == entry.size:
                number = int.from_bytes(value, "little", signed=True)
            self.net.written(t, node_id, (index, subindex), number)
        for listener in self.listeners:
            listener(t, node_id, kind, index, subindex, value, abort_code)

    def _mismatch(self, t, can_id, request, found):
        _t, ccs, index, subindex, _toggle, _data = request
        self.f.violate(
            t,
            "SDO-PAIR",
            can_id,
            f"the answer to the {_NAMES[ccs]} of 0x{index:04X}:{subindex}",
            found,
        )

    def _timed_out(self, t, can_id, server, how, t_req=None) -> bool:
        if t_req is None:
            t_req = server.request[0]
        self.f.check("SDO-TIMEOUT")
        if t - t_req <= contract.SDO_TIMEOUT_US:
            return False
        self.f.violate(
            t,
            "SDO-TIMEOUT",
            can_id,
            f"an answer within {contract.SDO_TIMEOUT_US} us of the request",
            f"none after {t - t_req} us; {how}",
        )
        return True

    def _abort_code(self, t, can_id, data):
        self.f.check("SDO-ABORT")
        code = struct.unpack_from("<I", data, 4)[0]
        if code not in ABORT_CODES:
            self.f.violate(t, "SDO-ABORT", can_id, "an abort code of CiA 301", f"0x{code:08X}")

    @staticmethod
    def _response_name(scs):
        return {
            SCS_UPLOAD_SEGMENT: "upload segment response",
            SCS_DOWNLOAD_SEGMENT: "download segment response",
            SCS_INITIATE_UPLOAD: "upload response",
            SCS_INITIATE_DOWNLOAD: "download response",
            SCS_ABORT: "abort",
        }.get(scs, f"scs {scs}")

    def finish(self, t_end):
        for node_id, server in self.servers.items():
            if server.request is not None:
                can_id = 0x600 + node_id
                self._timed_out(t_end, can_id, server, "the trace ended")
