"""Helpers of the real-time tests: exohil commands as child processes, their JSON, priority."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def exohil(*argv, **kwargs) -> subprocess.Popen:
    """`python -m hostsim.cli ARGV` from this tree, stdout (and stderr) as pipes."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "hostsim.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
        **kwargs,
    )


def last_json(text: str) -> dict:
    for line in reversed(text.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise AssertionError("no JSON line in %r" % text[-2000:])


def rt_priority_args() -> list[str]:
    """["--rt-priority", "10"] where this host lets us take SCHED_FIFO (root or
    CAP_SYS_NICE), else []: a heavily loaded host otherwise delays the controller's set-up
    past its SDO timeouts, and the behaviour under test needs a controller that got going."""
    if not hasattr(os, "sched_setscheduler"):
        return []
    try:
        proc = subprocess.run(
            [
                sys.executable,
                "-c",
                "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))",
            ],
            capture_output=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return []
    return ["--rt-priority", "10"] if proc.returncode == 0 else []
