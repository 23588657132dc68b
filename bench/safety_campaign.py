"""Fault campaign for docs/safety.md: every fault kind over scenarios, plants, seeds and
injection times, with the worst cases per kind.

    python bench/safety_campaign.py [--seeds 3] [--times 3] [--workers 2] [--json out.json]

Each case is one lockstep run through the safety harness (hostsim/safety): the fault is
injected at a seeded random time after the controller runs, the run lasts 1.2 s beyond it,
and the case's `injected` record (hostsim/faults/outcome.py) gives detection, safe time,
overtravel beyond the hard stroke and peak force; the plant invariants of exohil.testing
are checked on every case. The table prints per kind: cases, detected, detection time
(median, worst), safe time (worst), worst overtravel, peak force, what detected it and the
stop category. A measurement, not a test: `exohil campaign` (issue 14) will run such
campaigns at scale.
"""

import argparse
import json
import multiprocessing
import random
import statistics
import sys
import time

# per kind: the spec with {t} the time, {n} a drive 1..4; a kind's hazard is the spec's
TEMPLATES = {
    "drop": "drop:0x18{n}@{t}+300ms",
    "delay": "delay:{n}@{t}+500ms:5ms",
    "duplicate": "duplicate:controller@{t}+100ms",
    "corrupt": "corrupt:0x20{n}@{t}+100ms",
    "error-frames": "error-frames@{t}+20ms",
    "bus-off": "bus-off:{n}@{t}",
    "power-loss": "power-loss:{n}@{t}",
    "encoder-freeze": "encoder-freeze:{n}@{t}",
    "encoder-jump": "encoder-jump:{n}@{t}:5mm",
    "loadcell-offset": "loadcell-offset:{n}@{t}:150N",
    "loadcell-stuck": "loadcell-stuck:{n}@{t}",
    "runaway": "runaway:{n}@{t}",
    "push": "push:{n}@{t}+500ms:600N",
    "push-trunk": "push-trunk:y@{t}+500ms:60Nm",
    "heartbeat-stop": "heartbeat-stop:{n}@{t}",
    "overrun": "overrun@{t}:10ms",
    "controller-crash": "controller-crash@{t}",
    "sync-loss": "sync-loss@{t}",
}
SETTINGS = (("rod-exercise", "coupled"), ("rod-exercise", "independent"), ("lumbar", "coupled"))


def cases(seeds: int, times: int):
    for kind, template in TEMPLATES.items():
        for scenario, plant in SETTINGS:
            if kind == "push-trunk" and plant != "coupled":
                continue
            for seed in range(seeds):
                rng = random.Random("%s/%s/%s/%d" % (kind, scenario, plant, seed))
                for _ in range(times):
                    t_ms = rng.randrange(600, 2500)
                    spec = template.format(t="%dms" % t_ms, n=rng.randrange(1, 5))
                    yield kind, scenario, plant, seed, spec, t_ms * 1e-3


def run_one(args):
    from hostsim.safety import invariants
    from hostsim.safety.harness import SafetyCase, run_case

    kind, scenario, plant, seed, spec, t_s = args
    case = SafetyCase(scenario, duration_s=t_s + 1.2, seed=seed, plant=plant, faults=(spec,))
    try:
        outcome = run_case(case)
    except Exception as exc:  # a crash is a finding: report it, do not stop the campaign
        return {"kind": kind, "spec": spec, "error": repr(exc), "case": case.as_dict()}
    record = outcome.injected()[0]
    violations = []
    for check in (invariants.rods_within_stroke, invariants.rod_forces_within):
        try:
            check(outcome)
        except invariants.SafetyViolation as exc:
            violations.append(str(exc))
    return {
        "kind": kind,
        "scenario": scenario,
        "plant": plant,
        "seed": seed,
        "spec": spec,
        "record": record,
        "violations": violations,
        "phase": outcome.phase[-1],
    }


def summarise(rows):
    by_kind = {}
    for row in rows:
        by_kind.setdefault(row["kind"], []).append(row)
    table = []
    for kind, rows_k in by_kind.items():
        errors = [r for r in rows_k if "error" in r]
        ok = [r for r in rows_k if "error" not in r]
        detected = [r for r in ok if r["record"]["detected"]]
        det_ms = [1e3 * (r["record"]["t_detect_s"] - r["record"]["t_inject_s"]) for r in detected]
        safe = [r for r in detected if r["record"]["t_safe_s"] is not None]
        safe_ms = [1e3 * (r["record"]["t_safe_s"] - r["record"]["t_inject_s"]) for r in safe]
        by = sorted({r["record"]["detected_by"].split(":")[0] for r in detected})
        reasons = sorted(
            {r["record"]["detected_by"].split(": ", 2)[-1].split(" (")[0] for r in detected}
        )
        cats = sorted({str(r["record"]["stop_category"]) for r in detected})
        table.append(
            {
                "kind": kind,
                "cases": len(rows_k),
                "errors": len(errors),
                "detected": len(detected),
                "detect_ms_median": statistics.median(det_ms) if det_ms else None,
                "detect_ms_max": max(det_ms) if det_ms else None,
                "never_safe": len(detected) - len(safe),
                "safe_ms_max": max(safe_ms) if safe_ms else None,
                "overtravel_mm_max": max((r["record"]["max_overtravel_mm"] for r in ok), default=0),
                "force_N_max": max((r["record"]["max_force_N"] for r in ok), default=0),
                "detected_by": by,
                "reasons": reasons,
                "stop_categories": cats,
                "violations": sum(len(r["violations"]) for r in ok),
                "worst_detect_spec": max(
                    detected,
                    key=lambda r: r["record"]["t_detect_s"] - r["record"]["t_inject_s"],
                )["spec"]
                if detected
                else None,
            }
        )
    return table


def fmt(v, spec="%.1f"):
    return "-" if v is None else spec % v


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--times", type=int, default=3)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--kinds", nargs="*", help="only these kinds")
    p.add_argument("--json", help="write every row and the summary here")
    args = p.parse_args(argv)
    todo = [c for c in cases(args.seeds, args.times) if not args.kinds or c[0] in args.kinds]
    t0 = time.time()
    with multiprocessing.Pool(args.workers) as pool:
        rows = []
        for i, row in enumerate(pool.imap_unordered(run_one, todo), 1):
            rows.append(row)
            print(
                "\r%d/%d cases, %.0f s" % (i, len(todo), time.time() - t0), end="", file=sys.stderr
            )
    print(file=sys.stderr)
    table = summarise(rows)
    print(
        "| kind | cases | detected | detection median / worst (ms) | safe worst (ms) | "
        "never safe | overtravel (mm) | peak force (N) | detected by | category |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for t in table:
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
    errors = [r for r in rows if "error" in r]
    for r in errors:
        print("CRASH %s: %s" % (r["spec"], r["error"]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "summary": table}, f, indent=1, default=str)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
