"""Instructions per control cycle under valgrind's callgrind: the noise-free figure.

CPU time moves by +-20 % with the machine's load; instruction counts do not. Two default
lockstep runs of different lengths (Sizes.callgrind_s) under `valgrind --tool=callgrind`,
the real interpreter binary (os.path.realpath of sys.executable, not a pyenv shim, which
would count a shell too); (Ir_long - Ir_short) / (cycles_long - cycles_short) is the cost of
one cycle with start-up and imports cancelled. Without valgrind: skipped. With a baseline
checkout, the same there, and the ratio.
"""

import json
import shutil
import subprocess
import tempfile
from pathlib import Path

from hostsim.bench import ROOT, benchmark, python_exe
from hostsim.bench.proc import LOCKSTEP


def instructions(duration_s: float, root: Path) -> tuple[int, int]:
    """(instructions executed, cycles) of one default run of duration_s under callgrind."""
    with tempfile.TemporaryDirectory() as tmp:
        out_file = Path(tmp) / "callgrind.out"
        proc = subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--callgrind-out-file=%s" % out_file,
                python_exe(),
                "-c",
                LOCKSTEP,
                str(duration_s),
                "0",
                "",
            ],
            capture_output=True,
            text=True,
            timeout=7200,
            cwd=str(root),
        )
        if proc.returncode != 0:
            raise RuntimeError("callgrind run failed (rc %d): %s" % (proc.returncode, proc.stderr))
        cycles = json.loads(proc.stdout.strip().splitlines()[-1])["cycles"]
        for line in out_file.read_text().splitlines():
            if line.startswith(("summary:", "totals:")):
                return int(line.split()[1]), cycles
    raise RuntimeError("no instruction total in the callgrind output")


def per_cycle(sizes, root: Path) -> dict:
    short_s, long_s = sizes.callgrind_s
    ir_a, n_a = instructions(short_s, root)
    ir_b, n_b = instructions(long_s, root)
    return {
        "runs_s": [short_s, long_s],
        "instructions": [ir_a, ir_b],
        "cycles": [n_a, n_b],
        "instructions_per_cycle": round((ir_b - ir_a) / (n_b - n_a)),
        "startup_instructions": round(ir_a - n_a * (ir_b - ir_a) / (n_b - n_a)),
    }


@benchmark("callgrind", "instructions per 2 ms cycle of the default run (valgrind callgrind)")
def bench_callgrind(ctx) -> dict:
    if shutil.which("valgrind") is None:
        return {"skipped": "valgrind not installed"}
    if not ctx.sizes.callgrind_s:
        return {"skipped": "not at size %s (valgrind takes minutes)" % ctx.sizes.name}
    out = per_cycle(ctx.sizes, ROOT)
    out["headline"] = {"instructions_per_cycle": out["instructions_per_cycle"]}
    if ctx.baseline is not None:
        base = per_cycle(ctx.sizes, Path(ctx.baseline))
        out["baseline"] = base
        out["ratio_to_baseline"] = round(
            out["instructions_per_cycle"] / base["instructions_per_cycle"], 4
        )
    return out
