"""One run's system, built from its configuration: controller, drives, plant, random streams.

`build_system(config, scenario)` makes every node and the plant and wires them (power
stages to the plant, friction models to the shafts); it knows nothing of time or buses, so
the lockstep runner and the real-time runner build the same system. Each node comes in a
`NodeSlot` with the host's model of its processing time (a drive answers a SYNC after
`drive_response_us`, the controller computes for `controller_compute_us`, both drawn
uniformly per response) and its cost account (`kind`: firmware or drives).

Randomness comes from named streams: `RandomStreams(seed).rng(name)` is a generator seeded
from (seed, crc32(name)), so adding a stream, or drawing more from one, never changes the
others. Names in use: "controller.compute", "drive<n>.response", "drive<n>.sensors",
"friction.drift", and "faults.<i>" for the i-th fault spec (hostsim/faults/injector.py).

Units: time in integer microseconds, lengths in metres (plant), bit rates in bit/s.
"""

import dataclasses
import zlib
from dataclasses import dataclass, field

import numpy as np

from firmware.controller import ControllerConfig, ControllerNode
from firmware.supervisor import SupervisorConfig
from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.coupled import CoupledParams, CoupledPlant
from hostsim.plant.friction import LuGre, LuGreParams, default_friction_drift
from hostsim.plant.independent import IndependentRodPlant
from hostsim.plant.params import RodParams
from hostsim.scenario import Scenario
from hostsim.sync_design import synchronised
from hostsim.trackers import tracker_config_for
from hostsim.tuning import PdDesign
from protocol import ids, units

PLANTS = ("coupled", "independent")
FRICTIONS = ("coulomb", "lugre")


@dataclass
class RunConfig:
    duration_s: float = 20.0
    seed: int = 0
    bitrate: int = units.DEFAULT_BITRATE
    cycle_us: int = units.DEFAULT_CYCLE_US
    drive_response_us: tuple[int, int] = (80, 120)  # uniform, inclusive, per SYNC
    controller_compute_us: tuple[int, int] = (150, 250)
    # 200 us: inside the LuGre presliding limit (>= 0.38 ms over the drift's range, the
    # fastest rate the step must resolve) and converged to within the bounds that
    # tests/system/test_plant_substep.py holds against 100 us; it halves the plant's cost
    plant_substep_us: int = 200
    plant: str = "coupled"  # rods coupled through the wearer's trunk; or "independent"
    coupled: CoupledParams | None = None  # coupled plant's straps and trunk; None: defaults
    friction: str = "lugre"  # modified LuGre with drifting mu, v; or "coulomb" + viscous
    rod_params: RodParams = field(default_factory=RodParams)
    drive_config: DriveConfig = field(default_factory=DriveConfig)
    pd_design: PdDesign | None = None  # None: the design for the plant (hostsim/tuning.py)
    tracker: str = "pd"  # or "backstepping" (hostsim/trackers.py)
    # fault specs (strings like "drop:0x182@3s+300ms" or hostsim.faults.FaultSpec), applied
    # by the lockstep runner (hostsim/faults/injector.py); their randomness is "faults.<i>"
    faults: tuple = ()
    # synchronisation strategy added to the tracker (firmware/synchronisation.py)
    sync: str = "parallel"


class RandomStreams:
    """Independent generators by name, all from one seed."""

    def __init__(self, seed: int):
        self.seed = seed

    def rng(self, name: str) -> np.random.Generator:
        key = zlib.crc32(name.encode("utf-8"))
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(key,)))


@dataclass
class NodeSlot:
    """A node on the bus with the host's model of its processing time."""

    node: object
    kind: str  # cost account: "firmware" or "drives"
    response_us: tuple[int, int]
    rng: np.random.Generator
    # the next draws, last first, and the bounds they were drawn for: drawn 64 at a time,
    # the same numbers as one by one (a scalar draw costs about 10 us)
    _draws: list = field(default_factory=list, repr=False, compare=False)
    _draws_for: tuple | None = field(default=None, repr=False, compare=False)

    def response_delay_us(self) -> int:
        lo, hi = self.response_us
        if hi <= lo:
            return lo
        draws = self._draws
        if self._draws_for != (lo, hi):
            # new bounds (a test changed them mid-run): the rest of the batch is dropped,
            # deterministic still, though no longer the numbers scalar draws would give
            draws.clear()
            self._draws_for = (lo, hi)
        if not draws:
            draws.extend(reversed(self.rng.integers(lo, hi + 1, size=64).tolist()))
        return draws.pop()


@dataclass
class System:
    controller: ControllerNode
    drives: list
    plant: object
    friction_drifts: list  # (LuGre, drift) pairs to update at every SYNC
    slots: list[NodeSlot]


def build_plant(cfg: RunConfig, scenario: Scenario):
    if cfg.plant == "independent":
        return IndependentRodPlant(
            cfg.rod_params, scenario.initial_lengths_m, max_substep_us=cfg.plant_substep_us
        )
    if cfg.plant == "coupled":
        params = cfg.coupled or CoupledParams()
        params = dataclasses.replace(params, rod=cfg.rod_params)
        return CoupledPlant(params, scenario.initial_lengths_m, max_substep_us=cfg.plant_substep_us)
    raise ValueError("unknown plant %r: use one of %s" % (cfg.plant, ", ".join(PLANTS)))


def attach_friction(plant, kind: str, rng: np.random.Generator) -> list:
    """Give every shaft its friction model; returns the (LuGre, drift) pairs to update."""
    if kind == "coulomb":
        return []
    if kind != "lugre":
        raise ValueError("unknown friction %r: use one of %s" % (kind, ", ".join(FRICTIONS)))
    pairs = []
    for rod, stream in enumerate(rng.spawn(len(ids.DRIVE_NODE_IDS))):
        lugre = LuGre(LuGreParams())
        plant.set_shaft_friction(rod, lugre)
        pairs.append((lugre, default_friction_drift(stream)))
    return pairs


# the supervisor's strap stiffness for a plant without straps (the independent plant's rigid
# loads): its load-cell correction F / k of the rod lengths vanishes, as their sag does
RIGID_N_PER_M = 1 << 30


def supervisor_strap_N_m(cfg: RunConfig) -> int:
    """The stiffness the supervisor corrects rod lengths with (firmware/posture_monitor.py):
    the coupled plant's straps as configured (--strap-stiffness), none for rigid loads."""
    if cfg.plant != "coupled":
        return RIGID_N_PER_M
    coupled = cfg.coupled or CoupledParams()
    return max(1, round(coupled.strap.stiffness_N_per_m))


def controller_config(cfg: RunConfig, scenario: Scenario) -> ControllerConfig:
    tracker = synchronised(tracker_config_for(cfg), cfg)
    defaults = ControllerConfig(tracker, scenario.reference, cycle_us=cfg.cycle_us)
    supervisor = SupervisorConfig(
        tracker.torque_limit_permille,
        heartbeat_timeout_us=defaults.supervisor.heartbeat_timeout_us,
        strap_N_m=supervisor_strap_N_m(cfg),
    )
    return ControllerConfig(
        tracker, scenario.reference, cycle_us=cfg.cycle_us, supervisor=supervisor
    )


def build_system(cfg: RunConfig, scenario: Scenario) -> System:
    streams = RandomStreams(cfg.seed)
    plant = build_plant(cfg, scenario)
    drifts = attach_friction(plant, cfg.friction, streams.rng("friction.drift"))
    controller = ControllerNode(controller_config(cfg, scenario))
    compute = streams.rng("controller.compute")
    slots = [NodeSlot(controller, "firmware", cfg.controller_compute_us, compute)]
    drives = []
    for rod, node_id in enumerate(ids.DRIVE_NODE_IDS):
        drive = Cia402Drive(
            node_id,
            rod,
            plant,
            streams.rng("drive%d.sensors" % node_id),
            cfg.drive_config,
            cfg.rod_params.motor,
        )
        drives.append(drive)
        response = streams.rng("drive%d.response" % node_id)
        slots.append(NodeSlot(drive, "drives", cfg.drive_response_us, response))
    return System(controller, drives, plant, drifts, slots)
