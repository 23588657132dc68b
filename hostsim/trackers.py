"""The firmware tracker configuration for a run: which tracker, designed for which plant.

`tracker_config_for(config)` maps RunConfig.tracker to the firmware's tracker
configuration (an object with `new()` and `torque_limit_permille`):
- "pd": the parallel PD (firmware/rod_control.py), designed by hostsim/tuning.py for the
  plant (on the rotor for the coupled plant);
- "backstepping": the robust adaptive integral backstepping tracker
  (firmware/backstepping.py), designed by hostsim/tuning_backstepping.py for the plant
  (load-cell feedforward on the coupled plant only), the rod parameters and the cycle.

`describe(config)` and `constructor_args(config)` give a firmware configuration's
constructor arguments back, so that a recorded run's controller can be rebuilt elsewhere
(the MicroPython replays of tests/ and bench/).
"""

import inspect

from hostsim import tuning_backstepping
from hostsim.tuning import design_for_plant, design_pd

TRACKERS = ("pd", "backstepping")


def tracker_config_for(config):
    """The firmware tracker configuration of RunConfig `config`; ValueError for an unknown
    tracker name."""
    if config.tracker == "pd":
        return design_pd(config.rod_params, config.pd_design or design_for_plant(config.plant))
    if config.tracker == "backstepping":
        design = tuning_backstepping.design_for_plant(config.plant)
        return tuning_backstepping.design_backstepping(
            config.rod_params, design, cycle_us=config.cycle_us
        )
    raise ValueError("unknown tracker %r: use one of %s" % (config.tracker, ", ".join(TRACKERS)))


def constructor_args(config) -> list:
    """The positional arguments that rebuild a firmware configuration: its args() where it
    has one (BacksteppingConfig(*values)), else its constructor's parameters read back from
    the same-named attributes, in order."""
    if hasattr(config, "args"):
        return list(config.args())
    params = inspect.signature(type(config).__init__).parameters
    return [getattr(config, name) for name in params if name != "self"]


def describe(config) -> dict:
    """A firmware configuration as {module, class, kwargs}: its constructor's arguments, read
    back from the same-named attributes, or {module, class, args} for one that gives its
    positional arguments by args(); nested firmware configurations (a synchronised
    tracker's base tracker and strategy) described the same way."""
    cls = type(config)
    if hasattr(config, "args"):  # a positional configuration (BacksteppingConfig(*values))
        return {"module": cls.__module__, "class": cls.__name__, "args": list(config.args())}
    kwargs = {}
    for name in inspect.signature(cls.__init__).parameters:
        if name == "self":
            continue
        value = getattr(config, name)
        if type(value).__module__.startswith("firmware."):
            value = describe(value)
        kwargs[name] = value
    return {"module": cls.__module__, "class": cls.__name__, "kwargs": kwargs}
