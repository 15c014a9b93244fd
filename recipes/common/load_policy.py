"""A trained policy back from its run directory: config.json says what to build, checkpoint.pt holds the weights.

    policy, env, cfg = load_policy("runs/ppo/2026-12-16_10-00-00")
    returns = evaluate(policy, env, episodes=cfg.eval_episodes, seed=123)      # recipes/common/collector_source.py

Works for every deep recipe whose train() tracks ``policy`` (the dqn family, linear_q, the policy gradients).
The evaluation env comes with the training observation statistics when the run normalised observations.
The recipe is found by the name config.json gives, and its family's builders through its Config's classes
(``q_learning_family``), so this module, a layer below the recipes, imports none of them.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import sys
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
        raise ConfigError("run_dir", str(run_dir), "its checkpoint holds no policy (load_policy rebuilds the dqn "
                          "family, linear_q and the policy-gradient recipes)")

    from recipes.common import on_policy

    family = q_learning_family(cfg)
    if family is not None:
        env = family.make_env(cfg, train=False)
        make_network = getattr(mod, "make_network", family.make_network)  # a variant's own Q-network, if it has one
        policy = family.make_actor(cfg, env, require_discrete(cfg.env, recipe), make_network)
    else:
        env = getattr(mod, "make_env", on_policy.make_env)(cfg, train=False)  # (PPO+RND: its Atari episode rules)
        policy, _ = getattr(mod, "make_networks", on_policy.make_networks)(cfg, env)
        norm = find_transform(env, RunningObsNorm)
        if norm is not None and state.get("obs_norm") is not None:
            norm.load_state_dict(state["obs_norm"])
    policy.load_state_dict(state["policy"])
    policy.eval()
    if family is not None:  # act as the run's evaluations did (--eval-epsilon, --eval-sample)
        return family.make_eval_policy(cfg, policy, env), env, cfg
    return on_policy.make_eval_policy(cfg, policy), env, cfg


def q_learning_family(cfg):
    """The module that builds a Q-learning run's actor (``make_env``, ``make_network``, ``make_actor``,
    ``make_eval_policy``): the first module, along the MRO of the run's Config, that defines ``make_actor``.
    recipes.dqn for dqn and every recipe whose Config derives from dqn.Config (double_dqn, dueling_dqn,
    prioritized_dqn, linear_q); None for the policy-gradient recipes (built by recipes.common.on_policy).
    Those modules are loaded already, since the Config's classes come from them."""
    for cls in type(cfg).__mro__:
        module = sys.modules.get(cls.__module__)
        if module is not None and callable(getattr(module, "make_actor", None)):
            return module
    return None
