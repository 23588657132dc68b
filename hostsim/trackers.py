"""The firmware tracker configuration for a run: which tracker, designed for which plant.

`tracker_config_for(config)` maps RunConfig.tracker to the firmware's tracker
configuration (an object with `new()` and `torque_limit_permille`):
- "pd": the parallel PD (firmware/rod_control.py), designed by hostsim/tuning.py for the
  plant (on the rotor for the coupled plant);
- "backstepping": the robust adaptive integral backstepping tracker
  (firmware/backstepping.py), designed by hostsim/tuning_backstepping.py for the plant
  (load-cell feedforward on the coupled plant only), the rod parameters and the cycle.
"""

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
