"""Seeded, schedulable fault injection for lockstep runs (the API; docs/faults.md explains
every kind).

    from hostsim.faults import KINDS, FaultSpec, parse_spec

    spec = parse_spec("push:2@3s+500ms:400N")
    spec.kind, spec.target, spec.t_us, spec.duration_us, spec.value, spec.text
    # ('push', 2, 3000000, 500000, 400.0, 'push:2@3s+500ms:400N')

    exohil.run("lumbar", duration_s=5, faults=["sync-loss@3s", spec])
    # or RunConfig(faults=(...)); result.as_dict()["injected"]: one object per spec

Stable names (kept compatible; property-based tests build spec strings against them):
- `parse_spec(text) -> FaultSpec`; malformed text raises `FaultSpecError` (a ValueError)
  whose message is one line naming the spec and what is wrong.
- `FaultSpec(kind, target=None, t_us=0, duration_us=None, value=None)`: frozen, checked
  when built; `.text` is the canonical spec (`parse_spec(spec.text) == spec`), `.end_us`,
  `.node`, `.can_id`. target: None, a drive 1..4, "controller", a CAN id string "0x182",
  an axis "x" | "y" | "z". value: None, a float (N, mm, N m, probability), or int us for
  time values. A probability of 1 and the target "controller" of a controller-only kind
  are normalised to None (they are the defaults, written without).
- `KINDS`: kind name -> `Kind` with `.description`, `.syntax()`, `.target`, `.value`,
  `.duration`, `.example`, `.as_dict()` (what `exohil faults --json` prints).
- `format_time_us(t_us)`: the canonical time text (3s, 300ms, 250us).
- `with_time(text, t_us) -> FaultSpec`: a spec written without its @TIME
  (`push:1+200ms:300N`) scheduled at t_us (Session.inject's "now").
- The outcome (the JSON `injected` objects) is described in hostsim/faults/outcome.py.
The injector itself (hostsim/faults/injector.py) is the runner's business.
"""

from hostsim.faults.kinds import KINDS, Kind
from hostsim.faults.spec import FaultSpec, FaultSpecError, format_time_us, parse_spec, with_time

__all__ = [
    "KINDS",
    "FaultSpec",
    "FaultSpecError",
    "Kind",
    "format_time_us",
    "parse_spec",
    "with_time",
]
