"""A lockstep run's controller recorded so that a fresh controller can replay it elsewhere.

The MicroPython parity test (tests/firmware/test_controller_parity.py) and the controller
step benchmarks (bench/bench_controller_step.py, hostsim/bench/firmware_step.py) record
what the controller receives and when it steps, and describe its tracker configuration by
its constructor arguments, so that a script under MicroPython can build the same
controller and feed it the same inputs. Times in integer microseconds.
"""

import inspect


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


def tracker_spec(config, tracker: str) -> dict:
    """{tracker: its constructor arguments, "sync": [strategy class name, its arguments] or
    None}, for a tracker configuration that may be synchronised (tracker: "pd" or
    "backstepping", the key the replay scripts build from)."""
    sync = None
    if hasattr(config, "sync"):  # firmware.synchronisation.SynchronisedTrackerConfig
        sync = [type(config.sync).__name__, constructor_args(config.sync)]
        config = config.tracker
    return {tracker: constructor_args(config), "sync": sync}


def record_controller_run(runner) -> tuple[list, list]:
    """Run a lockstep runner to its end, recording its controller's inputs and outputs:
    events ["r", t_us, can_id, [bytes]] (a frame received) and ["s", t_us] (a step), and
    per step the frames it returned as [can_id, [bytes]] lists."""
    ctrl = runner.controller
    events, outputs = [], []
    receive, step = ctrl.receive, ctrl.step

    def rec_receive(frame, now_us):
        events.append(["r", now_us, frame.can_id, list(frame.data)])
        return receive(frame, now_us)

    def rec_step(now_us):
        events.append(["s", now_us])
        frames = step(now_us)
        outputs.append([[f.can_id, list(f.data)] for f in frames])
        return frames

    ctrl.receive, ctrl.step = rec_receive, rec_step
    runner.run()
    return events, outputs
