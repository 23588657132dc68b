"""A check's result for people: the summary table and the violations, as text or Markdown.

Both list every rule (checks made, violations, passed / VIOLATED / not exercised), the SYNC
interval statistics, then each kept violation with its time (seconds from the trace's first
frame), frame, rule and what was expected. The JSON form is engine.Result.as_dict().
"""

from hostsim.check.rules import BY_ID

_STATUS = {"passed": "passed", "violated": "VIOLATED", "not exercised": "not exercised"}


def _can_id(value):
    return "-" if value is None else f"0x{value:03X}"


def _sync_line(sync):
    if not sync.get("intervals"):
        return "SYNC: no interval seen"
    return (
        "SYNC intervals: {intervals}, min {min_us} us, median {median_us} us, "
        "p99 {p99_us} us, max {max_us} us".format(**sync)
    )


def _headline(d):
    return (
        f"{d['trace']}: {d['frames']} frames, {d['duration_s']:.6f} s, drives "
        + ",".join(str(n) for n in d["nodes"])
        + f"; {d['rules_checked']} rules checked, {d['rules_passed']} passed, "
        f"{d['rules_violated']} violated ({d['violations_total']} violations)"
    )


def text(d) -> str:
    lines = [_headline(d), ""]
    width = max(len(r["rule"]) for r in d["rules"])
    lines.append(f"{'rule':<{width}}  {'checks':>8}  {'violations':>10}  {'status':<13} source")
    for r in d["rules"]:
        lines.append(
            f"{r['rule']:<{width}}  {r['checks']:>8}  {r['violations']:>10}  "
            f"{_STATUS[r['status']]:<13} {r['source']}"
        )
    lines += ["", _sync_line(d["sync"])]
    if d["frames_skipped"]:
        lines.append(f"{d['frames_skipped']} frames of drives outside --nodes not checked")
    if d["violations"]:
        lines += ["", "violations (time from the first frame):"]
        for v in d["violations"]:
            lines.append(
                f"  {v['time_s']:12.6f} s  {_can_id(v['can_id']):>5}  {v['rule']}: "
                f"expected {v['expected']}; found {v['found']}"
            )
        if d["violations_total"] > len(d["violations"]):
            lines.append(
                f"  ({d['violations_total'] - len(d['violations'])} more: the first "
                "of each rule are listed)"
            )
    return "\n".join(lines)


def markdown(d) -> str:
    lines = [
        "# exohil check: " + d["trace"],
        "",
        _headline(d) + ".",
        "",
        "Rules and their sources: docs/check.md of exohil.",
        "",
        "| rule | source | checks | violations | status | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for r in d["rules"]:
        lines.append(
            f"| `{r['rule']}` | {r['source']} | {r['checks']} | {r['violations']} | "
            f"{_STATUS[r['status']]} | {BY_ID[r['rule']].description} |"
        )
    lines += ["", _sync_line(d["sync"]) + ".", ""]
    if d["violations"]:
        lines += [
            "## Violations",
            "",
            "| time (s) | COB-ID | rule | expected | found |",
            "|---|---|---|---|---|",
        ]
        for v in d["violations"]:
            lines.append(
                f"| {v['time_s']:.6f} | {_can_id(v['can_id'])} | `{v['rule']}` | "
                f"{v['expected']} | {v['found']} |"
            )
        if d["violations_total"] > len(d["violations"]):
            lines += ["", f"{d['violations_total'] - len(d['violations'])} more not listed."]
    else:
        lines.append("No violation.")
    return "\n".join(lines) + "\n"
