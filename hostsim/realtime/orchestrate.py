"""`exohil run --realtime`: the controller and the drives-with-plant as two processes.

Each side is an `exohil node ROLE --control-pipe` child (hostsim/cli/node.py) on the same
bus: the bus options' bus, or else a private hub (hostsim/hub.py) on a free loopback port
in this process. The drives start first; the controller, once it is on the bus, resets the
drives' communication and boots them (hostsim/realtime/side.py). With --log, this process
joins the bus as a listener too and writes every frame with its wall-clock time.

Ending, in an order that loses nothing: when the controller's duration is over, or at the
first SIGINT/SIGTERM here (the children run in their own session, so a terminal's Ctrl-C
reaches only this process), the controller stops sending; then the drives quick stop,
brake, stop sending and exit with their result; then the controller, which kept
receiving until then, exits with its own. The log is closed last. A child that dies is
reported with what the other side still gives.
"""

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time

from hostsim import busopts

READY_TIMEOUT_S = 20.0  # a child's start (imports, bus) on a loaded machine
STEP_TIMEOUT_S = 10.0  # each step of the ending


def _normal_priority() -> None:
    """In a child before exec: start as an ordinary process (a real-time parent's policy
    would run the child's imports at real-time priority, holding a core from the other
    side); the child takes its own priority once it is ready (hostsim/cli/node.py)."""
    if hasattr(os, "sched_setscheduler"):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


class _Child:
    def __init__(self, role: str, argv: list[str]):
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env = dict(os.environ)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.role = role
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hostsim.cli", "node", role, "--control-pipe", *argv],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,
            preexec_fn=_normal_priority,
        )
        self.lines: queue.SimpleQueue = queue.SimpleQueue()
        self.result = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                self.lines.put(json.loads(line))
            except ValueError:
                continue
        self.lines.put(None)  # the child closed its output: it ended

    def expect(self, key: str, timeout_s: float, interrupted=None) -> bool:
        """Wait for a line with `key` (the final result has 'role' and 'stats')."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if interrupted is not None and interrupted.is_set():
                return False
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            if line is None:
                return False
            if "stats" in line:
                self.result = line
            if key in line:
                return True
        return False

    def say(self, word: str) -> None:
        try:
            self.proc.stdin.write(word + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, ValueError, OSError):
            pass

    def release(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.proc.stdin.close()

    def finish(self, timeout_s: float) -> dict | None:
        self.release()
        self.expect("stats", timeout_s)
        try:
            self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        return self.result

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def _listen(config: dict, timeout_s: float, log):
    bus = busopts.open_bus(config, timeout_s)
    stop = threading.Event()

    def read():
        while not stop.is_set():
            try:
                msg = bus.recv(0.05)
            except Exception:  # the bus went away: the log keeps what it has
                return
            if msg is not None:
                log.on_message(msg)

    thread = threading.Thread(target=read, name="exohil-log", daemon=True)
    thread.start()

    def close():
        stop.set()
        thread.join(2.0)
        bus.shutdown()

    return close


def run_realtime(
    config: dict | None,
    side_argv: list[str],
    duration_s: float,
    log=None,
    bus_timeout_s: float = busopts.DEFAULT_OPEN_TIMEOUT_S,
    allow_non_loopback: bool = False,
    drives_argv=(),
) -> dict:
    """Run both sides; returns the run's result (see hostsim/cli/realtime.py)."""
    from hostsim.hub import SocketcandHub
    from hostsim.realtime.stats import combine

    hub = None
    if config is None:
        hub = SocketcandHub(port=0).start()
        config = hub.bus_kwargs("exohil")
    bus_argv = ["--bus-json", json.dumps(config), "--bus-timeout", str(bus_timeout_s)]
    if allow_non_loopback:
        bus_argv.append("--allow-non-loopback")
    interrupted = threading.Event()

    def on_signal(_signum, _frame):
        interrupted.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    close_listener = None
    children = []
    problems = []
    t0 = time.monotonic()
    try:
        if log is not None:
            close_listener = _listen(config, bus_timeout_s, log)
            time.sleep(0.1)  # the hub lets a client in shortly after its rawmode
        drives = _Child("drives", [*side_argv, *drives_argv, *bus_argv])
        children.append(drives)
        if not drives.expect("ready", READY_TIMEOUT_S, interrupted):
            problems.append("the drives side did not start")
        controller = None
        if not problems and not interrupted.is_set():
            controller = _Child(
                "controller", [*side_argv, "--duration", repr(duration_s), *bus_argv]
            )
            children.append(controller)
            if not controller.expect("ready", READY_TIMEOUT_S, interrupted):
                problems.append("the controller side did not start")
        if controller is not None and not problems:
            # the controller's own duration ends the run, or a signal here does
            while not interrupted.is_set():
                if controller.expect("quiesced", 0.2, interrupted):
                    break
                if controller.proc.poll() is not None and controller.lines.empty():
                    problems.append("the controller process ended early")
                    break
            if interrupted.is_set():
                controller.say("stop")
                controller.expect("quiesced", STEP_TIMEOUT_S)
        drives.say("stop")
        drives.expect("quiesced", STEP_TIMEOUT_S)
        drives_result = drives.finish(STEP_TIMEOUT_S)
        controller_result = controller.finish(STEP_TIMEOUT_S) if controller else None
    finally:
        for child in children:
            child.kill()
        if close_listener is not None:
            close_listener()
        if hub is not None:
            hub.stop()
        for sig, old in previous.items():
            signal.signal(sig, old)
    if drives_result is None:
        problems.append("the drives side gave no result")
    if controller is not None and controller_result is None:
        problems.append("the controller side gave no result")
    result = {
        "mode": "realtime",
        "bus": busopts.describe(config) + (" (private hub)" if hub else ""),
        "hub": hub.stats() if hub else None,
        "duration_s": duration_s,
        "wall_time_s": time.monotonic() - t0,
        "interrupted": interrupted.is_set(),
        "realtime": combine(controller_result, drives_result),
        "controller": controller_result["controller"] if controller_result else None,
        "drives": drives_result["drives"] if drives_result else None,
        "problems": problems,
    }
    return result
