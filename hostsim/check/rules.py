"""The rules `exohil check` applies to a trace: id, family, one-line meaning, source.

One table, read by the checker (every violation names one of these ids), by the report and
by docs/check.md, whose rule table is generated from it (`rule_table_markdown`;
tests/hostsim/test_check_docs.py holds the page equal to it). The checks themselves live in
the family modules of this package; their bounds come from protocol/ (contract.py, objects.py,
pdo.py, cia402.py, emcy.py, sdo.py), never from numbers of their own, except where a rule says
it is exohil's tolerance and why.

Sources: "CiA 301" (CANopen application layer), "CiA 402" (drive profile), "protocol" (our
contract, docs/protocol.md, generated from protocol/), "trace" (the file itself).
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    id: str
    family: str
    description: str
    source: str
    side: str  # "drive", "controller" or "trace": whose frames the rule judges


RULES = (
    Rule(
        "TRACE-WHOLE",
        "trace",
        "the file ends in a whole record (not cut off mid-frame or before its end marker)",
        "trace",
        "trace",
    ),
    Rule(
        "TRACE-ORDER",
        "trace",
        "timestamps never go backwards",
        "trace",
        "trace",
    ),
    Rule(
        "FRAME-ID",
        "frame",
        "every frame is a classic 11-bit data frame with a COB-ID of the contract",
        "protocol",
        "both",
    ),
    Rule(
        "FRAME-DLC",
        "frame",
        "every frame has the length its layout declares (SYNC: 0, or 1 with a 0x1019 counter)",
        "protocol",
        "both",
    ),
    Rule(
        "FRAME-VALUE",
        "frame",
        "field values within their declared ranges: NMT command and node id, heartbeat state, "
        "position within the stroke, torques within 0x6072, TPDO2 error code known",
        "protocol",
        "both",
    ),
    Rule(
        "NMT-BOOT",
        "nmt",
        "a drive's boot-up (heartbeat 0x00) comes before any other frame of that drive",
        "CiA 301",
        "drive",
    ),
    Rule(
        "NMT-STATE",
        "nmt",
        "the state a heartbeat reports is the one the NMT commands so far lead to",
        "CiA 301",
        "drive",
    ),
    Rule(
        "NMT-SERVICE",
        "nmt",
        "PDOs only while the drive is OPERATIONAL; no SDO while it is STOPPED",
        "CiA 301",
        "both",
    ),
    Rule(
        "SDO-PAIR",
        "sdo",
        "every SDO response answers the one outstanding request of that server, same kind, "
        "index and sub-index; no second request while one is outstanding",
        "CiA 301",
        "both",
    ),
    Rule(
        "SDO-SEGMENT",
        "sdo",
        "segmented transfers: segments only inside a transfer, toggle bit alternating",
        "CiA 301",
        "both",
    ),
    Rule(
        "SDO-TIMEOUT",
        "sdo",
        "every SDO request is answered within the controller's SDO timeout",
        "protocol",
        "drive",
    ),
    Rule(
        "SDO-ABORT",
        "sdo",
        "an abort carries an abort code CiA 301 defines",
        "CiA 301",
        "both",
    ),
    Rule(
        "HB-PERIOD",
        "heartbeat",
        "each producer's heartbeats come every 0x1017 (+-10 %): the drives' as written to "
        "them, the controller's equal to the drives' (contract)",
        "CiA 301",
        "both",
    ),
    Rule(
        "HB-CONSUMER",
        "heartbeat",
        "no gap in the controller's heartbeat longer than the consumer time 0x1016 it "
        "configured in the drives",
        "CiA 301",
        "controller",
    ),
    Rule(
        "SYNC-PERIOD",
        "sync",
        "SYNC every communication cycle 0x1006, early or late by at most 10 % of it",
        "CiA 301",
        "controller",
    ),
    Rule(
        "SYNC-COUNTER",
        "sync",
        "with a counter (0x1019 > 0), SYNC counts 1..0x1019 and wraps",
        "CiA 301",
        "controller",
    ),
    Rule(
        "PDO-TPDO1",
        "pdo",
        "each OPERATIONAL drive's TPDO1 follows every SYNC within the controller's TPDO1 "
        "deadline, once",
        "protocol",
        "drive",
    ),
    Rule(
        "PDO-TPDO2",
        "pdo",
        "each drive's TPDO2 comes on every 10th SYNC (0x1801:2)",
        "protocol",
        "drive",
    ),
    Rule(
        "PDO-RPDO1",
        "pdo",
        "the controller sends each OPERATIONAL drive one RPDO1 per cycle, before the next SYNC",
        "protocol",
        "controller",
    ),
    Rule(
        "402-STATE",
        "cia402",
        "every statusword shows one of the CiA 402 states",
        "CiA 402",
        "drive",
    ),
    Rule(
        "402-TRANSITION",
        "cia402",
        "every change of state is a transition of the CiA 402 state machine that the "
        "controlwords since the last statusword (or the drive's own fault, quick stop end "
        "and abort-connection reactions) allow",
        "CiA 402",
        "drive",
    ),
    Rule(
        "402-QUICK-STOP",
        "cia402",
        "quick stop: QUICK STOP ACTIVE within one cycle plus the TPDO1 deadline of the "
        "command; with 0x605A = 0 or 2, SWITCH ON DISABLED within the braking time",
        "CiA 402",
        "drive",
    ),
    Rule(
        "402-FAULT-REACTION",
        "cia402",
        "fault reaction: FAULT REACTION ACTIVE ends in FAULT within the braking time",
        "CiA 402",
        "drive",
    ),
    Rule(
        "402-DISABLE",
        "cia402",
        "disable voltage: SWITCH ON DISABLED within one cycle plus the TPDO1 deadline",
        "CiA 402",
        "drive",
    ),
    Rule(
        "EMCY-CODE",
        "emcy",
        "an EMCY's error code is of a class CiA 301 defines",
        "CiA 301",
        "both",
    ),
    Rule(
        "EMCY-REGISTER",
        "emcy",
        "the error register has the bits of the error code (generic bit with any error, "
        "0 with 0x0000)",
        "protocol",
        "both",
    ),
    Rule(
        "EMCY-FAULT",
        "emcy",
        "a drive whose statusword shows a fault has announced it by EMCY (within one cycle "
        "plus the TPDO1 deadline)",
        "CiA 402",
        "drive",
    ),
    Rule(
        "EMCY-RESET",
        "emcy",
        "a drive leaving FAULT sends EMCY 0x0000 (within one cycle plus the TPDO1 deadline)",
        "protocol",
        "drive",
    ),
    Rule(
        "CTRL-SETUP",
        "setup",
        "before starting a drive the controller ran the contract's set-up on it: every "
        "check and write of protocol/contract.py, in order, answered without abort",
        "protocol",
        "controller",
    ),
)

BY_ID = {rule.id: rule for rule in RULES}


def rule_table_markdown() -> str:
    """The rule table of docs/check.md, one row per rule."""
    lines = ["| rule | family | judges | source | meaning |", "|---|---|---|---|---|"]
    for rule in RULES:
        lines.append(
            f"| `{rule.id}` | {rule.family} | {rule.side} | {rule.source} | {rule.description} |"
        )
    return "\n".join(lines) + "\n"


TABLE_START = "<!-- rule table: generated from hostsim/check/rules.py"
TABLE_END = "<!-- end of rule table -->"


def with_rule_table(page: str) -> str:
    """The page with the text between its rule-table markers replaced by the table."""
    head, start, rest = page.partition(TABLE_START)
    marker_line, newline, rest = rest.partition("\n")
    _old, end, tail = rest.partition(TABLE_END)
    if not (start and newline and end):
        raise ValueError("the page has no rule-table markers")
    return head + start + marker_line + newline + rule_table_markdown() + end + tail


if __name__ == "__main__":  # python3 -m hostsim.check.rules docs/check.md: regenerate the table
    import sys

    with open(sys.argv[1], encoding="utf-8") as f:
        text = f.read()
    with open(sys.argv[1], "w", encoding="utf-8") as f:
        f.write(with_rule_table(text))
