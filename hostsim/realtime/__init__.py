"""Real time: exohil's nodes on python-can buses, paced by the wall clock.

- loop.py: the paced loop (absolute deadlines, a reader thread) and RealtimeNodeRunner;
- stats.py: frames, deadline misses, SYNC period and SYNC-to-TPDO1 latency of one side;
- side.py: the controller side or the drives-and-plant side, built by build_system;
- orchestrate.py: `exohil run --realtime`, both sides as two processes over one bus;
- log.py: a python-can log of what crossed the bus, with wall-clock timestamps.

docs/realtime.md describes the buses, the hub and the statistics.
"""

from hostsim.realtime.loop import PacedLoop, RealtimeNodeRunner

__all__ = ["PacedLoop", "RealtimeNodeRunner"]
