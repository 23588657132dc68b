"""Benchmark: SYNC jitter and deadlines of `exohil run --realtime` (two processes, a hub).

    python3 bench/realtime_jitter.py [--duration 60] [--rt-priority N] [--load N] [--json]

Runs `python -m hostsim.cli run --realtime --duration S --json` from this tree (a private
hub on loopback), optionally with N busy processes (one pure-Python loop each) alongside for
the whole run, and reports the SYNC period at the controller's sends (min, median, p99, max,
us), the SYNC-to-TPDO1 latency per drive, deadline misses, frames lost and send errors, and
the machine's load average before and after. The target (docs/realtime.md): at 500 Hz, SYNC
period p99 within 200 us of 2000 us and no deadline miss in 60 s. Exit status 0 if the run
met it, 1 if not.
"""

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PERIOD_US = 2000
P99_TOLERANCE_US = 200


def burn(stop_at: float) -> None:
    x = 0
    while time.monotonic() < stop_at:
        x = (x * 1103515245 + 12345) & 0xFFFFFFFF


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--rt-priority", type=int, default=None)
    parser.add_argument("--load", type=int, default=0, help="busy processes alongside")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    load_before = os.getloadavg()
    burners = []
    stop_at = time.monotonic() + args.duration + 60.0  # start-up and ending included
    for _ in range(args.load):
        p = multiprocessing.Process(target=burn, args=(stop_at,), daemon=True)
        p.start()
        burners.append(p)
    argv = [sys.executable, "-m", "hostsim.cli", "run", "--realtime", "--json"]
    argv += ["--duration", str(args.duration)]
    if args.rt_priority is not None:
        argv += ["--rt-priority", str(args.rt_priority)]
    try:
        out = subprocess.run(
            argv, cwd=ROOT, capture_output=True, text=True, timeout=args.duration + 300
        )
    finally:
        for p in burners:
            p.terminate()
            p.join()
    load_after = os.getloadavg()
    try:
        result = json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        print(out.stderr, file=sys.stderr)
        return 1
    rt = result["realtime"]
    sync = rt["sync_period_us"]
    report = {
        "duration_s": args.duration,
        "rt_priority": args.rt_priority,
        "extra_busy_processes": args.load,
        "cpus": os.cpu_count(),
        "load_average_before": load_before,
        "load_average_after": load_after,
        "exit_status": out.returncode,
        "controller_phase": (result["controller"] or {}).get("phase"),
        "tracked_cycles": (result["controller"] or {}).get("tracked_cycles"),
        "sync_period_us": sync,
        "sync_to_tpdo1_us": rt["sync_to_tpdo1_us"],
        "deadline_misses": rt["deadline_misses"],
        "frames_lost": rt["frames_lost"],
        "send_errors": rt["send_errors"],
        "stop_reason": (result["controller"] or {}).get("stop_reason"),
        "first_misses": {
            side: (rt[side] or {}).get("stats", {}).get("first_misses")
            for side in ("controller", "drives")
        },
    }
    met = (
        sync is not None
        and abs(sync["p99"] - PERIOD_US) <= P99_TOLERANCE_US
        and rt["deadline_misses"] == 0
    )
    report["target_met"] = met
    if args.json:
        print(json.dumps(report, sort_keys=True))
    else:
        print(
            "run --realtime %.0f s, rt priority %s, %d busy processes, %d CPUs, load %.1f -> %.1f"
            % (
                args.duration,
                args.rt_priority,
                args.load,
                os.cpu_count(),
                load_before[0],
                load_after[0],
            )
        )
        if sync:
            print(
                "SYNC period: min %(min).0f, median %(median).0f, p99 %(p99).0f, max %(max).0f us"
                " (%(count)d)" % sync
            )
        for node, d in sorted((rt["sync_to_tpdo1_us"] or {}).items()):
            print(
                "SYNC to TPDO1, drive %s: median %.0f, p99 %.0f, max %.0f us"
                % (node, d["median"], d["p99"], d["max"])
            )
        print(
            "deadline misses %d, frames lost %s, send errors %d; controller %s, exit %d"
            % (
                rt["deadline_misses"],
                (rt["frames_lost"] or {}).get("total"),
                rt["send_errors"],
                report["controller_phase"],
                out.returncode,
            )
        )
        if report["stop_reason"]:
            print("controller stop: %s" % report["stop_reason"])
        for side, misses in report["first_misses"].items():
            if misses:
                print("%s first misses: %s" % (side, misses[:4]))
        print("target (p99 within 200 us of 2000 us, no miss): %s" % ("met" if met else "NOT met"))
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
