"""Helpers of the real-time tests: exohil commands as child processes, a bus watcher."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.fixture
def children():
    """Child processes to kill if the test ends early (list.append them)."""
    procs = []
    yield procs
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
