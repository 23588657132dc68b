"""The end-of-campaign summary: per group, the distribution of the figures and the worst case.

A group is the cases sharing the labels of the campaign's group_by axes. Figures (case.py,
per case): detect_ms_max and safe_ms_max (the slowest fault's detection and safe time from
its injection, ms), tracking_error_mm_max and _rms (the worst rod's), peak_force_N_max,
platform.posture_error_deg.max (the trunk's against the reference posture), and every column
of the run summary ending in "sync_error_mm" (strategies that report one). Each gets
median, p99 and max over the group's cases that ran.

The worst case of a group is, in order: a case that errored or timed out, one whose run
failed its checks (`exohil run` would exit 1), one with an injected fault nothing detected,
then the largest value of the ranking figure: [campaign] worst, by default detect_ms_max
for a group with faults and tracking_error_mm_max for one without. Its replay is
`exohil run <its args> --log <case id>.log`: the run alone, with its CAN trace.
"""

import math

import numpy as np

FIGURES = (
    "detect_ms_max",
    "safe_ms_max",
    "tracking_error_mm_max",
    "tracking_error_mm_rms",
    "peak_force_N_max",
    "platform.posture_error_deg.max",
)
FAILED = ("error", "timeout")
_SEVERITY = {"error": 3, "timeout": 3, "run-failed": 2}


def _number(value):
    if value is None or isinstance(value, bool):
        return None
    if isinstance(value, int | float) and not math.isnan(value):
        return value
    return None


def figures_of(rows: list[dict]) -> list[str]:
    extra = sorted({k for r in rows for k in r if k.endswith("sync_error_mm")})
    return list(FIGURES) + extra


def summarise(rows: list[dict], worst: str | None = None) -> list[dict]:
    by_group: dict[str, list[dict]] = {}
    for row in sorted(rows, key=lambda r: r["case_index"]):
        by_group.setdefault(row["group"], []).append(row)
    names = figures_of(rows)
    out = []
    for group, members in by_group.items():
        ran = [r for r in members if r.get("status") not in FAILED]
        stats = {}
        for name in names:
            values = [v for v in (_number(r.get(name)) for r in ran) if v is not None]
            if values:
                p50, p99 = np.percentile(values, [50, 99])
                stats[name] = {"median": float(p50), "p99": float(p99), "max": max(values)}
            else:
                stats[name] = {"median": None, "p99": None, "max": None}
        has_faults = any(r.get("injected.0.spec") is not None for r in members)
        rank_by = worst or ("detect_ms_max" if has_faults else "tracking_error_mm_max")

        def rank(r, rank_by=rank_by):
            value = _number(r.get(rank_by))
            undetected = _number(r.get("undetected")) or 0
            return (
                _SEVERITY.get(r.get("status"), 0),
                1 if undetected > 0 else 0,
                -math.inf if value is None else value,
                -r["case_index"],  # ties: the first case
            )

        w = max(members, key=rank)
        out.append(
            {
                "group": group,
                "cases": len(members),
                "failed": sum(1 for r in members if r.get("status") in FAILED),
                "run_failed": sum(1 for r in members if r.get("status") == "run-failed"),
                "undetected": sum(int(_number(r.get("undetected")) or 0) for r in members),
                "figures": stats,
                "worst": {
                    "case_id": w["case_id"],
                    "status": w.get("status"),
                    "error": w.get("error") or w.get("problems"),
                    "ranked_by": rank_by,
                    "value": _number(w.get(rank_by)),
                    "replay": replay(w),
                },
            }
        )
    return out


def replay(row: dict) -> str | None:
    command = row.get("command")
    if not command:
        return None
    return f"{command} --log {row['case_id']}.log"


def _fmt(value) -> str:
    return "-" if value is None else "%.4g" % value


def format_groups(groups: list[dict]) -> str:
    lines = []
    for g in groups:
        lines.append(
            "%s: %d cases, %d failed, %d run-failed, %d undetected faults"
            % (g["group"], g["cases"], g["failed"], g["run_failed"], g["undetected"])
        )
        lines.append("  %-26s %10s %10s %10s" % ("figure", "median", "p99", "max"))
        for name, s in g["figures"].items():
            if s["max"] is None:
                continue
            lines.append(
                "  %-26s %10s %10s %10s" % (name, _fmt(s["median"]), _fmt(s["p99"]), _fmt(s["max"]))
            )
        w = g["worst"]
        why = f", {w['error']}" if w["error"] else ""
        lines.append(
            "  worst: case %s (%s %s, %s%s)"
            % (w["case_id"], w["ranked_by"], _fmt(w["value"]), w["status"], why)
        )
        if w["replay"]:
            lines.append("  replay: " + w["replay"])
    return "\n".join(lines)
