"""Chapter 12: distributed PPO on Ray — actors step envs, one learner updates, the same code on a laptop or a cluster.

    python -m recipes.distributed_ppo                                  # CartPole-v1, 2 actors × 4 envs, local Ray
    python -m recipes.distributed_ppo --env HalfCheetah-v5 --num-actors 4
    python -m recipes.distributed_ppo --env Ant-v5 --preset book --num-actors 8   # the book's: 4M steps per actor
    python -m recipes.distributed_ppo --ray-address auto               # join a running cluster (`ray start --head`)

Algorithm (book 12, synchronous and fully on-policy), every iteration:
    the learner puts θ (and the merged observation statistics) in Ray's object store, once
    each of the N actors steps its envs_per_actor envs T steps with π_θ and returns the rollout [E, T]
    the learner concatenates the N rollouts into one batch [N·E, T] and merges the actors' observation statistics
    ---- the update: PPO's, unchanged (recipes/ppo.py: update) -------------------------------------------
        A_t = GAE(γ, λ) with the learner's V;  K epochs of clipped-surrogate minibatch steps
    θ goes out again

The actors hold the policy only (π_θ acts; V lives on the learner, as in the book). Beyond the book, every actor
normalises observations with the same merged statistics (recipes/common/ray_rollouts.py). Ray restarts an actor
whose process dies and the run keeps its frame budget. frames count env steps over all actors; the book counts
steps per actor (summary.json has both).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from typing import ClassVar

from envs.errors import ConfigError
from envs.gym_envs import find_transform, make_gym_env
from envs.obs_norm import RunningObsNorm
from modules.pg_losses import ReturnScaler
from recipes import ppo
from recipes.common.collector_source import ReturnEvaluator
from recipes.common.config import check_int, main
from recipes.common.device import resolve_device, to_device
from recipes.common.learning import Trainer, anneal_lr
from recipes.common.on_policy import (env_kwargs, make_env, make_eval_policy, make_networks, make_optimizer,
                                      require_action_space, uses_obs_norm)
from recipes.common.ray_cluster import actor_options, ray_session
from recipes.common.ray_learners import LearnerGroup
from recipes.common.ray_rollouts import RaySource, actor_seed
from recipes.common.seeding import seed_everything

# The book's dist_ppo_continuous: one env per actor, 2048-step sequences, 4M steps per actor (total_frames is
# set from --num-actors); minibatch 2048 (sequence_length · epochs / 4). Classic control: ppo's book settings,
# one env per actor, the same budget per actor.
BOOK = {**ppo.BOOK_CONTINUOUS, "envs_per_actor": 1, "rollout_len": 2048, "minibatch_size": 2048}
BOOK_CLASSIC = {**ppo.BOOK_CLASSIC, "envs_per_actor": 1}
BOOK_STEPS_PER_ACTOR = 4_000_000


@dataclass
class Config(ppo.Config):
    num_actors: int = 2
    """N: Ray actors, each stepping its own envs with a policy copy (the book: 4, 8 or 16)"""
    envs_per_actor: int = 4
    """E: envs each actor steps together"""
    num_learners: int = 1
    """k: learner replicas sharing each minibatch, gradients all-reduced (book 12.3; torch.distributed, gloo); 1: the
    learner is this process alone"""
    ray_address: str = ""
    """empty: start a local Ray instance on this machine's cores (shut down at the end); auto or host:port: join a
    running cluster (`ray start --head` on one node, `ray start --address <head>:6379` on the others)"""
    num_envs: int | None = None
    """total training envs: always num_actors × envs_per_actor (set from them)"""

    PRESETS: ClassVar = {"cpu": {"MuJoCo": ppo.CPU_MUJOCO},
                         "book": {"continuous": BOOK, "classic control": BOOK_CLASSIC}}

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.num_envs is None:
            self.num_envs = self.num_actors * self.envs_per_actor

    def preset_values(self) -> dict:
        values = dict(super().preset_values())
        values.pop("num_envs", None)  # the envs are num_actors × envs_per_actor here
        if self.preset == "book":  # the book's budget is per actor
            values["total_frames"] = BOOK_STEPS_PER_ACTOR * self.num_actors
        return values

    def validate(self) -> None:
        for name in ("num_actors", "envs_per_actor", "num_learners"):
            check_int(self, name)
        if self.minibatch_size is not None and self.minibatch_size % self.num_learners:
            raise ConfigError("minibatch_size", self.minibatch_size, f"must be a multiple of --num-learners "
                              f"{self.num_learners} (each learner takes an equal share of every minibatch)")
        if self.num_envs != self.num_actors * self.envs_per_actor:
            raise ConfigError("num_envs", self.num_envs, f"is num_actors × envs_per_actor = "
                              f"{self.num_actors * self.envs_per_actor} here (leave it out)")
        super().validate()
        if self.num_learners > 1 and resolve_device(self.device).type != "cpu":
            raise ConfigError("device", self.device, f"with --num-learners {self.num_learners}: data-parallel "
                              "learners run on the CPU (gloo) so far; use --device cpu, or one learner on the GPU")


def make_actor_env(cfg: Config, index: int, **options):
    """Actor ``index``'s training envs (its own seeds; observation statistics from the learner); ``options`` go to
    make_gym_env."""
    return make_gym_env(cfg.env, num_envs=cfg.envs_per_actor, seed=actor_seed(cfg.seed, index),
                        **dict(sticky_actions=cfg.sticky_actions, obs_norm=uses_obs_norm(cfg),
                               env_kwargs=env_kwargs(cfg)) | options)


def learner_parts(cfg: Config, make_loss=ppo.make_loss, make_networks=make_networks, make_env=make_env):
    """The learner's evaluation envs, π_θ, V_w, loss and optimiser (a data-parallel replica builds the same)."""
    eval_env = make_env(cfg, train=False)  # the learner's envs: evaluation only (and the networks' specs)
    actor, value = make_networks(cfg, eval_env)  # π_θ(a|s), V_w(s)
    device = resolve_device(cfg.device)  # the learner's; actors act on their CPUs
    for net in (actor, value):  # before the loss, so that the loss's parameters are the published policy's
        net.to(device)
    loss_module = make_loss(cfg, actor, value).to(device)
    return eval_env, actor, value, loss_module, make_optimizer(cfg, loss_module, actor, value)


def replica_parts(cfg: Config, make_loss=ppo.make_loss, make_networks=make_networks, make_env=make_env):
    return learner_parts(cfg, make_loss, make_networks, make_env)[3:]


def train(cfg: Config, *, recipe: str = "distributed_ppo", make_loss=ppo.make_loss, update=ppo.update,
          make_actor_env=make_actor_env, make_networks=make_networks, make_env=make_env, curves=()) -> dict:
    """Trains on Ray actors and returns the summary (with per-actor frames, nodes, restarts, broadcast cost).
    Another recipe on these actors (PPO+RND) passes its name, its update and its components."""
    cfg.validate()
    require_action_space(cfg.env, recipe)
    seed_everything(cfg.seed)
    eval_env, actor, value, loss_module, optim = learner_parts(cfg, make_loss, make_networks, make_env)
    base_lrs = [group["lr"] for group in optim.param_groups]
    obs_norm = find_transform(eval_env, RunningObsNorm)  # frozen: holds the statistics merged from all actors
    scaler = ReturnScaler(cfg.gamma) if cfg.reward_norm else None
    device = resolve_device(cfg.device)
    evaluate = ReturnEvaluator(make_eval_policy(cfg, actor), eval_env, episodes=cfg.eval_episodes, seed=cfg.seed,
                               video=cfg.save_video, device=device)

    with (ray_session(cfg.ray_address, quiet=cfg.quiet),
          Trainer(recipe, cfg, evaluate=evaluate, curves=curves) as tr):
        source = RaySource(cfg, make_actor_env, make_networks, policy=actor, obs_norm=obs_norm)
        learners = None
        if cfg.num_learners > 1:  # k − 1 more learners, each on 1/k of every minibatch
            learners = LearnerGroup(cfg, partial(replica_parts, make_loss=make_loss, make_networks=make_networks,
                                                 make_env=make_env),
                                    loss_module, optim,
                                    actor_options=actor_options(cfg.num_actors + cfg.num_learners - 1))
        tr.track(policy=actor, loss=loss_module, optim=optim, obs_norm=obs_norm, reward_norm=scaler, source=source)
        tr.choose_paths(collection=source, loss=loss_module, evaluation=evaluate)  # --fast-path, once

        def count_step(loss):  # the NaN guard, then one more gradient step
            tr.check_finite(loss)
            tr.updates += 1

        learn_s, iterations = 0.0, 0
        try:
            for data in tr.batches(source):  # θ is published, the actors' rollouts come back as one batch
                t0 = time.perf_counter()
                if scaler is not None:
                    data["next", "reward"] = scaler(data["next", "reward"], data["next", "done"])
                if cfg.lr_anneal:
                    anneal_lr(optim, base_lrs, tr.frames, cfg.total_frames)
                data = to_device(data, device)
                if learners is None:
                    out = update(cfg, data, loss_module, optim, tr.frames, check=count_step)
                else:
                    out = learners.update(update, data, tr.frames, check=count_step)
                tr.log({f"train/{k}": v for k, v in out["losses"].items()})
                learn_s, iterations = learn_s + time.perf_counter() - t0, iterations + 1
            stats = source.stats()
            return tr.finish(**stats, frames_per_actor=[a["frames"] for a in stats["actors"]],
                             learner_update_ms=round(1e3 * learn_s / max(iterations, 1), 3))
        finally:  # the actors go, whatever stopped the run (the final checkpoint already holds their state)
            source.close()
            if learners is not None:
                learners.close()


if __name__ == "__main__":
    main(Config, train, description=__doc__)
