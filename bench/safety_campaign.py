"""The hazard table of docs/safety.md, from the fault campaign campaigns/safety_faults.toml.

    python bench/safety_campaign.py [-o safety.parquet] [--workers N] [--resume] [--limit N]
    python bench/safety_campaign.py --table-only safety.parquet

Runs the campaign with `exohil campaign` (its rows land in -o; --resume continues an
interrupted one), then prints per fault kind: cases, detected, detection time from the
injection (median, worst), safe time (worst), cases detected but never safe, overtravel
beyond the hard stroke, peak rod force, what detected it and the stop categories; and
checks every row: no overtravel, no rod force at the drives' 800 N trip or beyond, no case
that crashed. A measurement, not a test.
"""

import argparse
import os
import statistics
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from hostsim.campaign import results  # noqa: E402
from hostsim.cli import main as cli  # noqa: E402

CAMPAIGN = os.path.join(ROOT, "campaigns", "safety_faults.toml")
TRIP_N = 800.0  # the drives' own force trip (hostsim/drive)


def _ms(row, key):
    t = row.get(f"injected.0.{key}")
    return None if t is None else 1e3 * (t - row["injected.0.t_inject_s"])


def table(rows):
    by_kind = {}
    for row in rows:
        by_kind.setdefault(row["axis.fault"], []).append(row)
    out = []
    for kind, rows_k in by_kind.items():
        ran = [r for r in rows_k if r["status"] not in ("error", "timeout")]
        detected = [r for r in ran if r.get("injected.0.detected")]
        det = [_ms(r, "t_detect_s") for r in detected]
        safe = [s for s in (_ms(r, "t_safe_s") for r in detected) if s is not None]
        reasons = sorted(
            {r["injected.0.detected_by"].split(": ", 2)[-1].split(" (")[0] for r in detected}
        )
        cats = sorted({str(r["injected.0.stop_category"]) for r in detected})
        out.append(
            {
                "kind": kind,
                "cases": len(rows_k),
                "crashed": len(rows_k) - len(ran),
                "detected": len(detected),
                "detect_ms_median": statistics.median(det) if det else None,
                "detect_ms_max": max(det) if det else None,
                "safe_ms_max": max(safe) if safe else None,
                "never_safe": len(detected) - len(safe),
                "overtravel_mm_max": max(r["injected.0.max_overtravel_mm"] for r in ran),
                "force_N_max": max(r["peak_force_N_max"] for r in ran),
                "reasons": reasons,
                "stop_categories": cats,
            }
        )
    return out


def fmt(v, spec="%.1f"):
    return "-" if v is None else spec % v


def print_table(rows) -> int:
    print(
        "| kind | cases | detected | detection median / worst (ms) | safe worst (ms) | "
        "never safe | overtravel (mm) | peak force (N) | detected by | category |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    t_all = table(rows)
    for t in t_all:
        print(
            "| %s | %d | %d | %s / %s | %s | %d | %s | %s | %s | %s |"
            % (
                t["kind"],
                t["cases"],
                t["detected"],
                fmt(t["detect_ms_median"]),
                fmt(t["detect_ms_max"]),
                fmt(t["safe_ms_max"], "%.0f"),
                t["never_safe"],
                fmt(t["overtravel_mm_max"], "%.2f"),
                fmt(t["force_N_max"], "%.0f"),
                "; ".join(t["reasons"]),
                "/".join(t["stop_categories"]),
            )
        )
    bad = 0
    for r in rows:
        if r["status"] in ("error", "timeout"):
            print("CRASH %s: %s" % (r["command"], r["error"]))
            bad += 1
        elif r["injected.0.max_overtravel_mm"] > 0 or r["peak_force_N_max"] >= TRIP_N:
            print(
                "LIMIT %s: overtravel %.2f mm, peak force %.0f N"
                % (r["command"], r["injected.0.max_overtravel_mm"], r["peak_force_N_max"])
            )
            bad += 1
    print("%d cases; %d crashed or broke a limit" % (len(rows), bad))
    return 1 if bad else 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", default="safety.parquet", help="the campaign's results")
    p.add_argument("--workers", default=None, help="local worker processes")
    p.add_argument("--limit", default=None, help="only the first N cases")
    p.add_argument("--resume", action="store_true", help="continue an interrupted campaign")
    p.add_argument("--table-only", metavar="RESULTS", help="print the table of RESULTS")
    args = p.parse_args(argv)
    if args.table_only:
        return print_table(results.read_rows(args.table_only))
    argv = ["campaign", CAMPAIGN, "-o", args.output]
    for flag, value in (("--workers", args.workers), ("--limit", args.limit)):
        if value is not None:
            argv += [flag, value]
    if args.resume:
        argv.append("--resume")
    status = cli.main(argv)
    if status not in (0, 1):  # 1: some case is a finding; the table says which
        return status
    return print_table(results.read_rows(args.output))


if __name__ == "__main__":
    sys.exit(main())
