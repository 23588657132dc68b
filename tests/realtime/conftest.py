"""The real-time tests' fixture: child processes killed if a test ends early."""

import pytest


@pytest.fixture
def children():
    """Child processes to kill if the test ends early (list.append them)."""
    procs = []
    yield procs
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
