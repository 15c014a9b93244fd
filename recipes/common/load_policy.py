"""A trained policy back from its run directory: config.json says what to build, checkpoint.pt holds the weights.

    policy, env, cfg = load_policy("runs/ppo/2026-12-16_10-00-00")
    returns = evaluate(policy, env, episodes=cfg.eval_episodes, seed=123)      # recipes/common/collector_source.py

Works for every deep recipe whose train() tracks ``policy`` (the dqn family, linear_q, the policy gradients).
The evaluation env comes with the training observation statistics when the run normalised observations.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from pathlib import Path

from envs.errors import ConfigError
from envs.gym_envs import find_transform, require_discrete
from envs.obs_norm import RunningObsNorm
from recipes.common.checkpoint import CheckpointError, load_checkpoint
from recipes.common.config import saved_options


def load_policy(run_dir: str | Path, which: str = "last", *, episodes: int | None = None, render: bool = False):
    """(policy, evaluation env, config) of a run; ``which``: "last" (checkpoint.pt, the network at the end or at
    the last checkpoint) or "best" (best.pt, the network of the best evaluation). The
    policy acts as the run's evaluations did (greedy, or ε-greedy / sampling where the run said so). The env
    batches ``episodes`` envs (default: the run's --eval-episodes) and keeps rgb frames with ``render``."""
    run_dir = Path(run_dir)
    files = {"last": "checkpoint.pt", "best": "best.pt"}
    if which not in files:
        raise ConfigError("which", which, 'one of "last" (checkpoint.pt) or "best" (best.pt)')
    try:
        recipe = json.loads((run_dir / "config.json").read_text())["recipe"]
    except (OSError, ValueError, KeyError):
        raise ConfigError("run_dir", str(run_dir), "has no readable config.json of a recipe run") from None
    try:
        mod = importlib.import_module(f"recipes.{recipe}")
    except ModuleNotFoundError:
        raise ConfigError("run_dir", str(run_dir), f"was made by {recipe!r}, which is not a recipe here") from None
    cfg = mod.Config(**{**saved_options(mod.Config, str(run_dir)), "resume": None, "run_dir": str(run_dir)})
    cfg = dataclasses.replace(cfg, eval_episodes=episodes or cfg.eval_episodes, save_video=render)
    try:
        state = load_checkpoint(run_dir / files[which], expect={"recipe": recipe, "env": cfg.env})
    except CheckpointError as e:
        raise ConfigError("run_dir", str(run_dir), str(e)) from None
    if "policy" not in state:
        raise ConfigError("run_dir", str(run_dir), f"its checkpoint holds no policy (load_policy rebuilds the dqn family, linear_q and "
                          "the policy-gradient recipes)")

    from recipes import dqn
    from recipes.common import on_policy

    if isinstance(cfg, dqn.Config):
        env = dqn.make_env(cfg, train=False)
        make_network = getattr(mod, "make_network", dqn.make_network)  # a variant's own Q-network, if it has one
        policy = dqn.make_actor(cfg, env, require_discrete(cfg.env, recipe), make_network)
    else:
        env = getattr(mod, "make_env", on_policy.make_env)(cfg, train=False)  # (PPO+RND: its Atari episode rules)
        policy, _ = getattr(mod, "make_networks", on_policy.make_networks)(cfg, env)
        norm = find_transform(env, RunningObsNorm)
        if norm is not None and state.get("obs_norm") is not None:
            norm.load_state_dict(state["obs_norm"])
    policy.load_state_dict(state["policy"])
    policy.eval()
    if isinstance(cfg, dqn.Config):  # act as the run's evaluations did (--eval-epsilon, --eval-sample)
        return dqn.make_eval_policy(cfg, policy, env), env, cfg
    return on_policy.make_eval_policy(cfg, policy), env, cfg
