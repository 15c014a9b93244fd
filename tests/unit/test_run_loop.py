"""The run loop (recipes/common/learning.py Trainer) with a fake data source and a fake evaluator: the protocol a
Ray actor pool or a self-play pipeline plugs into. Also presets and --resume RUN_DIR from the command line."""

import json
from dataclasses import dataclass

import pytest
import torch
from tensordict import TensorDict

from recipes import dqn, ppo
from recipes.common.config import preset_help
from recipes.common.learning import LearningConfig, NonFiniteLoss, Trainer
from tests.conftest import run_main


class CountingSource:
    """Batches of 10 'frames' holding a running counter; its state is the counter (exact resume)."""

    def __init__(self):
        self.t = 0

    def next(self):
        self.t += 1
        return TensorDict(x=torch.full((10,), float(self.t)), batch_size=[10])

    def episode_returns(self, batch):
        return [float(batch["x"][0])] if self.t % 2 == 0 else []

    def state_dict(self):
        return {"t": self.t}

    def load_state_dict(self, state):
        self.t = state["t"]


class WinRate:
    """An evaluator reporting a win rate and an Elo, as self-play would."""

    def __init__(self):
        self.calls = []

    def __call__(self, k):
        self.calls.append(k)
        return {"win_rate": min(1.0, 0.25 * (k + 1)), "elo": 1000.0 + 50 * k}


@dataclass
class FakeConfig(LearningConfig):
    env: str = "a-board-game"


def cfg(tmp_path, **kw):
    return FakeConfig(**{**dict(total_frames=100, eval_every=30, checkpoint_every=40, run_dir=str(tmp_path / "r"),
                                    logger="csv", quiet=True), **kw})


def run(config, source, evaluate, crash_at=None):
    with Trainer("fake", config, evaluate=evaluate, metric="win_rate") as tr:
        tr.track(source=source)
        for batch in tr.batches(source):
            if crash_at is not None and tr.frames == crash_at:
                raise RuntimeError("crash")
            tr.updates += 1
        return tr.finish()


def test_the_loop_drives_any_source_and_evaluator(tmp_path):
    evaluate = WinRate()
    s = run(cfg(tmp_path), CountingSource(), evaluate)
    assert s["frames"] == 100 and s["updates"] == 10
    assert evaluate.calls == [0, 1, 2, 3]  # at 30, 60, 90 frames and at the end
    assert [f for f, _ in s["eval_history"]] == [30, 60, 90, 100]
    assert s["final_eval_win_rate"] == 1.0 and s["best_eval_win_rate"] == 1.0
    assert s["final_train_return"] is not None
    metrics = (tmp_path / "r" / "metrics.csv").read_text()
    assert "eval/elo" in metrics and "eval/win_rate" in metrics and "train/episode_return" in metrics
    assert (tmp_path / "r" / "learning_curve.png").stat().st_size > 1000


def test_a_crash_then_resume_continues_the_source_exactly(tmp_path):
    a = run(cfg(tmp_path / "a"), CountingSource(), WinRate())
    with pytest.raises(RuntimeError):
        run(cfg(tmp_path / "b"), CountingSource(), WinRate(), crash_at=70)  # after the checkpoint at 40
    b = run(cfg(tmp_path / "b", resume=str(tmp_path / "b" / "r")), CountingSource(), WinRate())
    assert a["eval_history"] == b["eval_history"] and a["frames"] == b["frames"] == 100
    state = torch.load(tmp_path / "b" / "r" / "checkpoint.pt", weights_only=False)["state"]
    assert state["source"] == {"t": 10}


class SlowSource(CountingSource):
    """A batch every 50 ms: a time limit, not the frame budget, ends the run."""

    def next(self):
        import time

        time.sleep(0.05)
        return super().next()


def test_a_time_limit_stops_the_run_after_a_final_evaluation_and_a_resume_sums_the_sittings(tmp_path):
    evaluate = WinRate()
    s = run(cfg(tmp_path, total_frames=10**9, eval_every=10**8, time_limit_min=0.01), SlowSource(), evaluate)
    assert s["stopped_by"] == "time limit" and 0.6 <= s["wall_time_s"] < 5 and 0 < s["frames"] < 10**9
    assert [f for f, _ in s["eval_history"]] == [s["frames"]] and evaluate.calls == [0]  # evaluated once, at the end
    more = run(cfg(tmp_path, total_frames=10**9, eval_every=10**8, time_limit_min=0.02,
                   resume=str(tmp_path / "r")), SlowSource(), WinRate())  # a later sitting with more time
    assert more["frames"] > s["frames"] and 1.2 <= more["wall_time_s"] < 8 and more["stopped_by"] == "time limit"
    done = run(cfg(tmp_path / "b", time_limit_min=60), CountingSource(), WinRate())
    assert done["stopped_by"] == "frame budget" and done["frames"] == 100
    with pytest.raises(Exception, match="time_limit_min|time-limit-min"):
        cfg(tmp_path, time_limit_min=0).validate()


def test_the_nan_guard_works_without_a_gym_env(tmp_path):
    with Trainer("fake", cfg(tmp_path), evaluate=WinRate(), metric="win_rate") as tr:
        with pytest.raises(NonFiniteLoss):
            tr.check_finite(torch.tensor(float("nan")))


# --- presets ---------------------------------------------------------------------------------------------
def test_ppo_cpu_preset_runs_what_it_says_on_mujoco():
    assert ppo.Config(env="HalfCheetah-v5").num_envs == 64 and ppo.Config().num_envs == 8
    assert ppo.Config(env="HalfCheetah-v5", num_envs=8).num_envs == 8  # passed: kept, even equal to the default
    assert ppo.Config(env="Ant-v5", preset="book").rollout_len == 2048


def test_help_lists_what_each_preset_sets_per_env_family():
    text = preset_help(ppo.Config)
    assert "--preset cpu, MuJoCo: num_envs=64" in text and "--preset book, Atari:" in text
    assert "--preset book, classic control:" in preset_help(dqn.Config)


def test_config_json_records_the_preset_and_every_effective_option(tmp_path, monkeypatch, capsys):
    run_dir = tmp_path / "r"
    code, _, err = run_main("dqn", ["--preset", "book", "--total-frames", "8", "--eval-episodes", "1",
                                    "--learning-starts", "4", "--run-dir", str(run_dir), "--logger", "none", "--quiet"],
                            monkeypatch, capsys)
    assert code == 0, err
    saved = json.loads((run_dir / "config.json").read_text())
    assert saved["preset"] == "book" and saved["batch_size"] == 32 and saved["total_frames"] == 8
    assert saved["learning_starts"] == 4


def test_resume_with_the_run_directory_alone_restores_its_options(tmp_path, monkeypatch, capsys):
    run_dir = tmp_path / "r"
    options = ["--seed", "7", "--total-frames", "256", "--frames-per-batch", "64", "--num-envs", "4",
               "--eval-every", "128", "--eval-episodes", "1", "--learning-starts", "64", "--hidden", "16"]
    code, _, err = run_main("dqn", [*options, "--run-dir", str(run_dir), "--logger", "none", "--quiet"],
                            monkeypatch, capsys)
    assert code == 0, err
    code, _, err = run_main("dqn", ["--resume", str(run_dir), "--total-frames", "384", "--quiet"], monkeypatch, capsys)
    assert code == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["frames"] == 384 and summary["seed"] == 7
    code, _, err = run_main("dqn", ["--resume", str(run_dir), "--seed", "8", "--quiet"], monkeypatch, capsys)
    assert code == 2 and "--seed 7" in err and "other options" in err


# --- load_policy -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("recipe, options", [
    ("dueling_dqn", dict(total_frames=256, frames_per_batch=64, num_envs=4, learning_starts=64, hidden=(16,))),
    ("dqn", dict(total_frames=256, frames_per_batch=64, num_envs=4, learning_starts=64, hidden=(16,),
                 eval_epsilon=0.5)),
    ("ppo", dict(env="InvertedPendulum-v5", total_frames=256, num_envs=2, rollout_len=64)),
])
def test_load_policy_rebuilds_the_network_that_was_evaluated(recipe, options, tmp_path):
    """The rebuilt policy, evaluated with the seed of the run's last evaluation, scores what that evaluation did."""
    import importlib

    from recipes.common.collector_source import evaluate
    from recipes.common.load_policy import load_policy

    mod = importlib.import_module(f"recipes.{recipe}")
    summary = mod.train(mod.Config(**options, eval_every=256, eval_episodes=2, run_dir=str(tmp_path / "r"),
                                   logger="none", quiet=True))
    policy, env, cfg = load_policy(tmp_path / "r")
    assert cfg.seed == 0 and cfg.total_frames == 256
    k = len(summary["eval_history"]) - 1
    returns = evaluate(policy, env, 2, seed=cfg.seed * 1_000_003 + 7_919 * (k + 1))
    assert sum(returns) / 2 == pytest.approx(summary["final_eval_return"])


def test_load_policy_refuses_what_is_not_a_run(tmp_path):
    from envs.errors import ConfigError
    from recipes.common.load_policy import load_policy

    with pytest.raises(ConfigError, match="config.json"):
        load_policy(tmp_path)


def test_evaluate_cli_plays_a_finished_runs_policy_and_records_video(tmp_path, monkeypatch, capsys):
    import sys

    from recipes import evaluate as evaluate_cli

    ppo.train(ppo.Config(env="InvertedPendulum-v5", total_frames=128, num_envs=2, rollout_len=64, eval_every=128,
                         eval_episodes=1, run_dir=str(tmp_path / "r"), logger="none", quiet=True))
    monkeypatch.setattr(sys, "argv", ["evaluate", str(tmp_path / "r"), "--episodes", "3", "--save-video"])
    evaluate_cli.main()
    out = capsys.readouterr().out
    assert "ppo (last network) at" in out and "over 3 episodes" in out
    assert (tmp_path / "r" / "videos" / "evaluate_seed12345.mp4").stat().st_size > 1000
    first = evaluate_cli.evaluate_run(evaluate_cli.Config(run_dir=str(tmp_path / "r"), episodes=3))
    assert first == evaluate_cli.evaluate_run(evaluate_cli.Config(run_dir=str(tmp_path / "r"), episodes=3))
    monkeypatch.setattr(sys, "argv", ["evaluate", str(tmp_path / "nothing")])
    with pytest.raises(SystemExit) as e:
        evaluate_cli.main()
    assert e.value.code == 2 and capsys.readouterr().err.startswith("error: --run-dir")  # names what is wrong


# --- the best network --------------------------------------------------------------------------------------
class Scores:
    """An evaluator returning given win rates in turn."""

    def __init__(self, values):
        self.values = values

    def __call__(self, k):
        return {"win_rate": self.values[k]}


def test_best_pt_holds_the_best_evaluation_and_the_summary_the_last_three(tmp_path):
    s = run(cfg(tmp_path), CountingSource(), Scores([0.5, 0.9, 0.7, 0.6]))
    best = torch.load(tmp_path / "r" / "best.pt", weights_only=False)["state"]
    assert best["best"] == {"frames": 60, "eval_index": 1, "win_rate": 0.9}
    assert "source" not in best
    assert s["best_eval_win_rate"] == 0.9 and s["best_eval_frames"] == 60 and s["final_eval_win_rate"] == 0.6
    assert s["mean_last3_eval_win_rate"] == pytest.approx((0.9 + 0.7 + 0.6) / 3)


def test_load_policy_best_rebuilds_the_best_evaluated_network(tmp_path):
    from recipes.common.collector_source import evaluate
    from recipes.common.load_policy import load_policy

    summary = dqn.train(dqn.Config(total_frames=1024, frames_per_batch=64, num_envs=4, learning_starts=64,
                                   hidden=(16,), eval_every=128, eval_episodes=2, run_dir=str(tmp_path / "r"),
                                   logger="none", quiet=True))
    history = [v for _, v in summary["eval_history"]]
    k = history.index(max(history))
    policy, env, cfg = load_policy(tmp_path / "r", which="best")
    returns = evaluate(policy, env, 2, seed=cfg.seed * 1_000_003 + 7_919 * (k + 1))
    assert sum(returns) / 2 == pytest.approx(summary["best_eval_return"])
    from envs.errors import ConfigError

    with pytest.raises(ConfigError, match='"best"'):
        load_policy(tmp_path / "r", which="first")
