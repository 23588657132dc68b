"""Fault runs are deterministic: the same seed and specs give byte-identical CAN logs, the
probabilities come from the seed's "faults.<i>" streams, and a run with faults is the run
without them up to its first injection."""

from hostsim.canio import FrameLogger
from hostsim.runner import LockstepRunner, RunConfig
from hostsim.scenario import SCENARIOS
from hostsim.system import RandomStreams

SPECS = ("corrupt:0x182@150ms+40ms:0.3", "drop:controller@160ms+20ms:0.2", "push:1@170ms:50N")


def _log(path, seed, specs, duration_s=0.25):
    runner = LockstepRunner(
        SCENARIOS["rod-exercise"](), RunConfig(duration_s=duration_s, seed=seed, faults=specs)
    )
    logger = FrameLogger(str(path))
    runner.add_listener(logger)
    runner.run()
    logger.close()
    return path.read_bytes(), runner


def test_same_seed_and_specs_give_the_same_bytes(tmp_path):
    first, runner = _log(tmp_path / "a.log", 3, SPECS)
    second, _ = _log(tmp_path / "b.log", 3, SPECS)
    assert first == second
    assert runner.bus.stats.corrupted_frames > 0


def test_each_spec_draws_from_its_own_stream_of_the_seed():
    runner = LockstepRunner(
        SCENARIOS["rod-exercise"](), RunConfig(duration_s=0.1, seed=3, faults=SPECS)
    )
    for i, rng in enumerate(runner.faults._rngs):
        expected = RandomStreams(3).rng("faults.%d" % i)
        assert rng.random() == expected.random()


def test_a_fault_run_is_the_fault_free_run_up_to_its_injection(tmp_path):
    clean, _ = _log(tmp_path / "clean.log", 0, ())
    faulty, _ = _log(tmp_path / "faulty.log", 0, ("sync-loss@200ms",))
    cut = "(%d.200000)" % 1767225600  # LOG_EPOCH_S + 0.2 s: the injection
    before_clean = [line for line in clean.decode().splitlines() if line.split()[0] < cut]
    before_faulty = [line for line in faulty.decode().splitlines() if line.split()[0] < cut]
    assert before_clean and before_clean == before_faulty
    assert clean != faulty
