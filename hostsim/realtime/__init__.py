"""Real time: exohil's nodes on python-can buses, paced by the wall clock.

- loop.py: the paced loop (absolute deadlines, a reader thread) and RealtimeNodeRunner;
- stats.py: frames, deadline misses, SYNC period and SYNC-to-TPDO1 latency of one side;
- side.py: the controller side or the drives-and-plant side, built by build_system;
- orchestrate.py: `exohil run --realtime`, both sides as two processes over one bus;
- log.py: a python-can log of what crossed the bus, with wall-clock timestamps.

Importing the package imports nothing of python-can (the CLI's light commands import it);
`from hostsim.realtime import RealtimeNodeRunner` loads loop.py on first use.
docs/realtime.md describes the buses, the hub and the statistics.
"""

ROLES = ("controller", "drives")


def __getattr__(name):
    if name in ("PacedLoop", "RealtimeNodeRunner"):
        from hostsim.realtime import loop

        return getattr(loop, name)
    raise AttributeError(name)


__all__ = ["ROLES", "PacedLoop", "RealtimeNodeRunner"]
