"""The run loop's phase hooks (recipes/common/learning.py: Trainer.timers, listen_phases): every phase is timed and
reported to a listener as it starts and ends, and a run with a listener computes what a run without one does."""

import torch

from recipes import dqn
from recipes.common import learning
from recipes.common.checkpoint import load_checkpoint
from tests.unit.test_run_loop import CountingSource, WinRate, cfg, run

TINY = dict(total_frames=256, frames_per_batch=64, num_envs=2, learning_starts=64, eval_every=128, eval_episodes=2,
            checkpoint_every=128, logger="none", quiet=True)


def test_each_phase_is_timed_and_reported_as_it_starts_and_ends(tmp_path):
    events = []

    def listen(trainer, phase, seconds):
        events.append((phase, seconds is None, trainer.frames))

    with learning.listen_phases(listen):
        summary = run(cfg(tmp_path), CountingSource(), WinRate())
    assert not learning._listeners  # the listener is gone after the block
    assert summary["frames"] == 100
    starts = [(p, f) for p, start, f in events if start]
    ends = [p for p, start, _ in events if not start]
    assert sorted(ends) == sorted(p for p, _ in starts)  # every phase that starts ends
    assert [p for p, _ in starts].count("collect") == 10 and [p for p, _ in starts].count("update") == 10
    assert [f for p, f in starts if p == "evaluate"] == [30, 60, 90, 100]  # the schedule, unchanged
    assert [p for p, _ in starts].count("checkpoint") == 3 and [p for p, _ in starts][-1] == "plot"  # 40, 80, end
    # a phase never starts inside another: each start is followed by its own end
    flat = [(p, start) for p, start, _ in events]
    assert all(flat[i][1] and flat[i + 1] == (flat[i][0], False) for i in range(0, len(flat), 2))


def test_trainer_timers_add_up_the_phases(tmp_path):
    seconds = {}

    def listen(trainer, phase, s):
        if s is not None:
            seconds[phase] = seconds.get(phase, 0.0) + s

    with learning.listen_phases(listen):
        with learning.Trainer("fake", cfg(tmp_path), evaluate=WinRate(), metric="win_rate") as tr:
            source = CountingSource()
            tr.track(source=source)
            for _ in tr.batches(source):
                pass
            tr.finish()
            timers = tr.timers
    assert set(timers) == set(learning.PHASES)
    assert all(abs(timers[p] - seconds[p]) < 1e-9 for p in learning.PHASES)
    assert all(t >= 0 for t in timers.values())


def test_a_listener_changes_no_result(tmp_path):
    """The hooks only read the clock: DQN with and without a listener ends with the same evaluations and
    network."""
    def train(name, listen):
        torch.manual_seed(0)
        c = dqn.Config(**TINY, run_dir=str(tmp_path / name))
        if listen:
            with learning.listen_phases(lambda *a: None):
                return dqn.train(c)
        return dqn.train(c)

    plain, listened = train("plain", False), train("listened", True)
    assert plain["eval_history"] == listened["eval_history"] and plain["updates"] == listened["updates"]
    a, b = (load_checkpoint(tmp_path / name / "checkpoint.pt")["policy"] for name in ("plain", "listened"))
    assert a and a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
