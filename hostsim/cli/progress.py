"""The progress bar of a command that simulates: simulated seconds on stderr.

It shows after 1 s and only on a terminal (tqdm is imported only then), so that pipes,
logs and tests see nothing of it. Units: seconds of simulated time.
"""

import sys


def simulated_seconds_bar(total_s: float, enabled: bool = True):
    """A tqdm bar over total_s simulated seconds, or None (disabled, or stderr is no
    terminal). Advance it with bar.update(done_s - bar.n); close it."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(
        total=round(total_s, 3),
        unit="s",
        delay=1.0,
        disable=None,
        desc="simulated",
        leave=False,
        file=sys.stderr,
        bar_format="{desc} {n:.1f}/{total:.1f} s |{bar}| {elapsed}<{remaining}",
    )
