"""Chapter 13 end to end: PPO + RND on DeepSea from code and the CLI, crash + resume, the Montezuma preset on the
real ALE (rooms visited in summary.json), and (slow) the demonstration: RND solves DeepSea where PPO does not."""

import json

import pytest
import torch

from recipes import ppo, ppo_rnd
from tests.conftest import run_main
from tests.recipes.test_dqn_recipes import check_outputs, one_line_error
from tests.recipes.test_pg_recipes import Crash, crash_in_batch

TINY = dict(size=6, num_envs=4, rollout_len=8, minibatch_size=16, total_frames=256, eval_every=128, eval_episodes=2,
            checkpoint_every=64)


def test_runs_on_deep_sea_and_writes_its_outputs(quiet, tmp_path):
    summary = ppo_rnd.train(ppo_rnd.Config(**TINY, **quiet))
    on_disk, state = check_outputs(tmp_path / "run", summary, recipe="ppo_rnd", env="deep-sea", frames=256,
                                   evals=[128, 256])
    assert on_disk["updates"] == 8 * 4 * 2  # 8 batches × 4 epochs × (32 frames / 16)
    assert (tmp_path / "run" / "training_curves.png").stat().st_size > 1000  # r_int, predictor loss, ...
    rnd = {k for k in state["loss"] if k.startswith("rnd.")}
    assert {"rnd.obs_stats.mean", "rnd.return_stats.var", "rnd._extra_state"} <= rnd  # all RND learns is saved
    assert any(k.startswith("rnd.predictor.") for k in rnd) and any(k.startswith("rnd.target.") for k in rnd)


def test_crash_then_resume_equals_the_uninterrupted_run(tmp_path):
    a_dir, b_dir = tmp_path / "a", tmp_path / "b"

    def run(run_dir=None, resume=None, **components):
        cfg = ppo_rnd.Config(**TINY, run_dir=None if resume else str(run_dir), resume=resume, logger="none",
                             quiet=True)
        return ppo_rnd.train(cfg, **components)

    run(a_dir)
    with pytest.raises(Crash):
        run(b_dir, before_update=crash_in_batch(5, ppo.set_clip))
    run(resume=str(b_dir))
    a, b = (json.loads((d / "summary.json").read_text()) for d in (a_dir, b_dir))
    for key in ("frames", "updates", "eval_history", "final_train_return"):
        assert a[key] == b[key], key
    sa, sb = (torch.load(d / "checkpoint.pt", weights_only=False)["state"] for d in (a_dir, b_dir))
    for k in sa["loss"]:  # π, both value heads, the predictor, the target and RND's statistics
        if k.endswith("_extra_state"):
            assert torch.equal(sa["loss"][k]["running_return"], sb["loss"][k]["running_return"])
        else:
            assert torch.equal(sa["loss"][k], sb["loss"][k]), k


def test_cli_errors_are_one_line(monkeypatch, capsys, tmp_path):
    base = ["--run-dir", str(tmp_path / "r"), "--logger", "none"]
    code, _, err = run_main("ppo_rnd", ["--env", "CartPole-v1", "--size", "8", *base], monkeypatch, capsys)
    assert code == 2 and "size" in one_line_error(err)
    code, _, err = run_main("ppo_rnd", ["--c-int", "-1", *base], monkeypatch, capsys)
    assert code == 2 and "--c-int" in one_line_error(err)
    code, _, err = run_main("ppo_rnd", ["--env", "NoSuchEnv-v0", *base], monkeypatch, capsys)
    assert code == 2 and "NoSuchEnv-v0" in one_line_error(err)


def test_help_lists_the_rnd_options(monkeypatch, capsys):
    code, out, _ = run_main("ppo_rnd", ["--help"], monkeypatch, capsys)
    assert code == 0
    for flag in ("--gamma-int", "--c-ext", "--c-int", "--int-reward-norm", "--size", "--preset"):
        assert flag in out, flag


def test_book_preset_is_montezuma_with_the_book_settings():
    cfg = ppo_rnd.Config(preset="book")
    assert cfg.env == "ALE/MontezumaRevenge-v5"
    assert (cfg.num_envs, cfg.rollout_len, cfg.minibatch_size, cfg.lr, cfg.gamma, cfg.gamma_int) == (
        32, 128, 1024, 1e-4, 0.999, 0.99)
    assert (cfg.c_ext, cfg.c_int, cfg.clip_epsilon, cfg.clip_epsilon_end, cfg.sticky_actions) == (2, 1, .1, .1, .25)
    assert not cfg.normalize_advantage and cfg.int_reward_norm == "running"
    assert ppo_rnd.Config(preset="book", env="deep-sea", size=8).env == "deep-sea"


def test_montezuma_preset_smoke_reports_rooms_visited(quiet, tmp_path):
    """1,024 agent steps = 4,096 emulator frames of the real game with the book's settings (smaller batches)."""
    cfg = ppo_rnd.Config(preset="book", num_envs=4, rollout_len=64, minibatch_size=128, total_frames=1024,
                         eval_every=1024, eval_episodes=1, **quiet)
    summary = ppo_rnd.train(cfg)
    on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert on_disk["frames"] == summary["frames"] == 1024
    assert on_disk["final_eval_rooms_visited"] >= 1 and on_disk["max_eval_rooms_visited"] >= 1
    assert on_disk["eval_extras_history"][-1][0] == 1024
    from recipes.evaluate import Config as EvalConfig, evaluate_run

    out = evaluate_run(EvalConfig(str(tmp_path / "run"), episodes=1))  # rebuilt with the book's episode rules
    assert out["recipe"] == "ppo_rnd" and out["mean_rooms_visited"] >= 1


# The demonstration (benchmarks/deep_sea.py, docs/results/deep_sea.jsonl). DeepSea 16: PPO + RND's final evaluation
# is optimal on every seed measured; plain PPO with its defaults never reaches the reward, even with a longer
# budget. The budget here is twice what the slowest RND seed measured needed to first solve it.
DEMO_SIZE, DEMO_BUDGET = 16, 60_000


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rnd_solves_deep_sea_where_plain_ppo_never_finds_the_reward(seed, tmp_path):
    common = dict(env="deep-sea", size=DEMO_SIZE, seed=seed, total_frames=DEMO_BUDGET, eval_every=DEMO_BUDGET // 4,
                  logger="none", quiet=True)
    rnd = ppo_rnd.train(ppo_rnd.Config(**common, run_dir=str(tmp_path / "rnd")))
    assert rnd["final_eval_return"] >= 0.9, rnd["eval_history"]  # the optimal path: 0.99
    plain = ppo.train(ppo.Config(**common, run_dir=str(tmp_path / "ppo")))
    train_returns = torch.load(tmp_path / "ppo" / "checkpoint.pt", weights_only=False)["state"]["trainer"][
        "train_returns"]
    assert max(r for _, r in train_returns) < 0.5  # no training episode ever reached the reward
    assert plain["best_eval_return"] < 0.5
