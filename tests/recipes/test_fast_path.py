"""--fast-path auto|off|require: one decision per run, recorded in config.json and summary.json, printed where a
part falls back, refused with exit 2 under require; auto and off give the same run, bit for bit."""

import json
from pathlib import Path

import pytest
import torch
from torchrl.objectives import ClipPPOLoss

from recipes import dqn, ppo
from recipes.common.fast_path import FastPath
from tests.conftest import run_main

ALL_FAST = {"collection": {"fast": True}, "loss": {"fast": True}, "evaluation": {"fast": True}}


def short(mod, tmp_path, name, **kw):
    frames = dict(total_frames=2048, eval_every=1024, eval_episodes=3) if mod is ppo else dict(
        total_frames=2048, eval_every=1024, eval_episodes=3, learning_starts=256, frames_per_batch=128)
    return mod.Config(**{"run_dir": str(tmp_path / name), "logger": "none", "quiet": True, **frames, **kw})


def params(run_dir: Path) -> dict:
    state = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)["state"]
    return {"policy": state["policy"], "optim": state["optim"]}


@pytest.mark.parametrize("mod", [ppo, dqn], ids=["ppo", "dqn"])
def test_default_runs_take_every_fast_path_and_say_so(mod, tmp_path):
    summary = mod.train(short(mod, tmp_path, "auto"))
    assert summary["paths"] == ALL_FAST
    assert json.loads((tmp_path / "auto" / "config.json").read_text())["paths"] == ALL_FAST


@pytest.mark.parametrize("mod", [ppo, dqn], ids=["ppo", "dqn"])
def test_off_gives_the_same_run_bit_for_bit(mod, tmp_path):
    fast, off = mod.train(short(mod, tmp_path, "auto")), mod.train(short(mod, tmp_path, "off", fast_path="off"))
    assert all(not route["fast"] and route["why"] == "--fast-path off" for route in off["paths"].values())
    assert fast["eval_history"] == off["eval_history"]
    a, b = params(tmp_path / "auto"), params(tmp_path / "off")
    for part in ("policy",):
        assert a[part].keys() == b[part].keys()
        for k in a[part]:
            assert torch.equal(a[part][k], b[part][k]), k


def test_a_stock_torchrl_loss_runs_and_says_which_path_it_got(tmp_path, capsys):
    cfg = short(ppo, tmp_path, "stock", quiet=False)

    def stock_loss(cfg, actor, critic):  # a user's swap: TorchRL's own ClipPPOLoss
        loss = ClipPPOLoss(actor, critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=cfg.entropy_coef)
        loss.make_value_estimator(gamma=cfg.gamma, lmbda=cfg.gae_lambda)
        return loss

    summary = ppo.train(cfg, make_loss=stock_loss)
    assert summary["paths"]["collection"] == {"fast": True} and summary["paths"]["evaluation"] == {"fast": True}
    assert summary["paths"]["loss"] == {"fast": False, "why": "ClipPPOLoss has no fast path (it runs as it is)"}
    out = capsys.readouterr().out
    assert out.count("fast path: the loss runs on TorchRL's path: ClipPPOLoss has no fast path") == 1
    assert "fast path: the collection" not in out and "fast path: the evaluation" not in out


def test_quiet_prints_no_fallback(tmp_path, capsys):
    ppo.train(short(ppo, tmp_path, "quiet", loss_impl="torchrl"))
    assert "fast path" not in capsys.readouterr().out


def test_require_refuses_at_once_naming_the_part_and_the_component(tmp_path, monkeypatch, capsys):
    code, out, err = run_main("ppo", ["--fast-path", "require", "--loss-impl", "torchrl", "--total-frames", "1024",
                                      "--run-dir", str(tmp_path / "r"), "--logger", "none"], monkeypatch, capsys)
    assert code == 2
    assert "--fast-path 'require' is not allowed: the loss (ClipPPOLoss) cannot run fast" in err
    assert "Traceback" not in err
    assert not (tmp_path / "r" / "checkpoint.pt").exists()  # stopped before the first batch


def test_require_runs_when_every_part_is_fast(tmp_path):
    assert ppo.train(short(ppo, tmp_path, "req", fast_path="require"))["paths"] == ALL_FAST


def test_an_unknown_mode_is_a_clear_error():
    from envs.errors import ConfigError

    with pytest.raises(ConfigError, match="--fast-path 'fast' is not allowed: one of auto, off, require"):
        ppo.Config(fast_path="fast").validate()
    with pytest.raises(ConfigError):
        FastPath("fast")


def test_atari_collection_falls_back_with_its_reason():
    """Atari's frame stack is not a transform the tensor step knows: the collection says so."""
    from envs.gym_envs import make_gym_env
    from modules.policies import make_actor_critic
    from recipes.common.collector_source import CollectorSource

    env = make_gym_env("ALE/Pong-v5", num_envs=1, seed=0)
    actor, critic = make_actor_critic(env)
    source = CollectorSource(env, actor, frames_per_batch=4, seed=0)
    assert "info entries (life_lost)" in source.fast_path_why_not()
    loss = ppo.make_loss(ppo.Config(env="ALE/Pong-v5"), actor, critic)
    assert loss.fast_path_why_not() is None  # (the loss runs fast on frames: its forms read "pixels")
    source.close()
