"""The on-policy loop every Part III recipe shares: act with π_θ, estimate advantages A_t, step θ along
a policy-gradient loss, repeat. A recipe supplies its loss and its advantage estimate; this file the rest.

    for each batch of N envs × T steps acted by π_θ (or of whole episodes, for Monte Carlo returns):
        estimate A_t and the value targets            (the recipe's `estimate`)
        for each epoch, for each minibatch:           (1 × 1 for REINFORCE/actor-critic; PPO: several)
            θ ← θ − lr ∇ loss                         (the recipe's loss: REINFORCE, A2C or clipped PPO)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type

from envs.gym_envs import action_space, find_transform, is_atari, is_mujoco, make_env, sync_obs_norm
from envs.obs_norm import RunningObsNorm
from modules.pg_losses import EpisodeBatcher, ReturnScaler
from modules.policies import make_actor_critic
from recipes.common.config import check_int, check_positive, check_unit
from recipes.common.errors import ConfigError
from recipes.common.learning import LearningConfig, Trainer, apply_preset
from recipes.common.seeding import seed_everything


@dataclass
class PGConfig(LearningConfig):
    """Options of every policy-gradient recipe."""

    env: str = "CartPole-v1"
    """gymnasium id: CartPole-v1, Acrobot-v1, a MuJoCo task (HalfCheetah-v5, InvertedPendulum-v5, Ant-v5, ...) or an ALE id"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: settings that learn in minutes on a CPU; book: the book's settings for every option left at its default"""
    gamma: float = 0.99
    """discount factor γ"""
    lr: float = 1e-3
    """Adam learning rate of π_θ (of the whole network when π and V share one)"""
    value_lr: float = 1e-3
    """Adam learning rate of V_w when it is a separate network"""
    hidden: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the MLPs (classic control and MuJoCo; Atari uses the Nature CNN)"""
    activation: Literal["tanh", "relu"] = "tanh"
    """activation of the MLPs"""
    shared: bool = False
    """one torso for π and V with two heads (Atari always shares its CNN)"""
    rollout_len: int = 64
    """T: steps each training env takes per batch (a batch is num_envs × T frames)"""
    epochs: int = 1
    """passes over each batch"""
    minibatch_size: int | None = None
    """frames per gradient step (none: the whole batch, one step per epoch)"""
    entropy_coef: float = 0.0
    """c_H: weight of the entropy bonus H(π(·|s)) (book 9.6)"""
    value_coef: float = 0.5
    """c_V: weight of the value loss"""
    normalize_advantage: bool = True
    """standardise A_t over each batch (mean 0, std 1)"""
    recompute_advantage: bool = False
    """re-estimate A_t with the updated V before each epoch after the first (default: once per batch)"""
    max_grad_norm: float | None = 0.5
    """clip the gradient norm (none: no clipping)"""
    obs_norm: Literal["auto", "on", "off"] = "auto"
    """normalise observations by running mean/std, clipped to ±10 (auto: on for MuJoCo tasks); evaluation uses the training statistics, frozen"""
    reward_norm: bool = False
    """scale rewards by the running std of the discounted return (as gymnasium's NormalizeReward; MuJoCo PPO)"""
    lr_anneal: bool = False
    """decay the learning rates linearly to 0 over total_frames"""
    eval_sample: bool = False
    """evaluate by sampling a ~ π(·|s) (default: deterministic, the most likely action or the Gaussian mean μ)"""
    sticky_actions: float = 0.0
    """Atari: probability of repeating the previous action (0 = the book's NoFrameskip-v4)"""
    total_frames: int = 200_000
    eval_every: int = 10_000

    def validate(self) -> None:
        super().validate()
        check_unit(self, "gamma")
        check_unit(self, "sticky_actions")
        for name in ("lr", "value_lr"):
            check_positive(self, name)
        for name in ("rollout_len", "epochs"):
            check_int(self, name)
        if self.minibatch_size is not None:
            check_int(self, "minibatch_size")
        for name in ("entropy_coef", "value_coef"):
            if getattr(self, name) < 0:
                raise ConfigError(name, getattr(self, name), "must be >= 0")
        if self.max_grad_norm is not None:
            check_positive(self, "max_grad_norm")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ConfigError("hidden", self.hidden, "must be one or more positive layer sizes, e.g. --hidden 64 64")

    @property
    def frames_per_batch(self) -> int:
        return self.num_envs * self.rollout_len


def uses_obs_norm(cfg: PGConfig) -> bool:
    """--obs-norm resolved: auto is on for MuJoCo tasks."""
    return cfg.obs_norm == "on" or (cfg.obs_norm == "auto" and is_mujoco(cfg.env))


def require_action_space(env_id: str, recipe: str, *, continuous_only: bool = False) -> gym.Space:
    """The env's action space, or a ConfigError if this recipe cannot act in it."""
    space = action_space(env_id)
    box = isinstance(space, gym.spaces.Box) and len(space.shape) == 1
    if continuous_only and not box:
        raise ConfigError("env", env_id, f"{recipe} is for continuous actions (a Gaussian policy); {env_id} has "
                          f"{space}. Try HalfCheetah-v5, Hopper-v5 or InvertedPendulum-v5, or use actor_critic/ppo")
    if not box and not isinstance(space, gym.spaces.Discrete):
        raise ConfigError("env", env_id, f"{recipe} handles Discrete or 1-D Box action spaces; {env_id} has {space}")
    return space


def make_optimizer(cfg: PGConfig, actor, critic) -> torch.optim.Optimizer:
    """Adam, with the book's two learning rates when π and V are separate networks."""
    actor_params = list(actor.parameters())
    ids = {id(p) for p in actor_params}
    critic_params = [p for p in critic.parameters() if id(p) not in ids] if critic is not None else []
    groups = [{"params": actor_params, "lr": cfg.lr}]
    if critic_params:
        groups.append({"params": critic_params, "lr": cfg.lr if cfg.shared else cfg.value_lr})
    return torch.optim.Adam(groups, fused=True)  # fused: one kernel for all tensors, ~3× faster on CPU


def normalize(x: torch.Tensor) -> torch.Tensor:
    return (x - x.mean()) / (x.std() + 1e-8)


def minibatches(data, size: int | None):
    """A random partition of ``data`` [B] into minibatches of ``size`` (the whole batch if None)."""
    if size is None or size >= data.shape[0]:
        yield data
        return
    perm = torch.randperm(data.shape[0])
    for start in range(0, data.shape[0] - size + 1, size):  # the last partial minibatch is dropped
        yield data[perm[start:start + size]]


def train(cfg: PGConfig, *, recipe: str, make_loss, estimate, episodes: bool = False, critic: bool = True,
          continuous_only: bool = False, book=None, before_update=None) -> dict:
    """Trains and returns the summary.

    ``make_loss(cfg, actor, critic)`` builds the loss module; ``estimate(cfg, data, loss)`` writes ``advantage``
    (and ``value_target``) into a batch under no_grad; ``episodes`` gives batches of whole episodes (Monte
    Carlo returns); ``before_update(cfg, loss, frames)`` sets schedules (PPO's clip ε); ``book(cfg)`` is the
    preset."""
    if cfg.preset == "book" and book is not None:
        cfg = apply_preset(cfg, book(cfg))
    cfg.validate()
    require_action_space(cfg.env, recipe, continuous_only=continuous_only)
    seed_everything(cfg.seed)
    atari = is_atari(cfg.env)
    obs_norm = uses_obs_norm(cfg)
    env = make_env(cfg.env, num_envs=cfg.num_envs, seed=cfg.seed, sticky_actions=cfg.sticky_actions,
                   obs_norm=obs_norm)
    eval_env = make_env(cfg.env, num_envs=cfg.eval_episodes, seed=cfg.seed + 1, train=False, obs_norm=obs_norm,
                        sticky_actions=cfg.sticky_actions, render=cfg.save_video)

    actor, value = make_actor_critic(env, hidden=cfg.hidden, activation=cfg.activation, shared=cfg.shared,
                                     critic=critic)  # π_θ(a|s), V_w(s)
    loss_module = make_loss(cfg, actor, value)
    if atari and hasattr(loss_module, "set_keys"):  # TorchRL losses: a lost life ends the episode for learning
        loss_module.set_keys(done="end_of_life", terminated="life_lost")  # (only); the score counts whole games
    optim = make_optimizer(cfg, actor, value)
    params = [p for group in optim.param_groups for p in group["params"]]
    eval_policy = actor
    if cfg.eval_sample:
        def eval_policy(td):
            with set_exploration_type(ExplorationType.RANDOM):
                return actor(td)

    batcher = EpisodeBatcher() if episodes else None
    scaler = ReturnScaler(cfg.gamma) if cfg.reward_norm else None
    base_lrs = [group["lr"] for group in optim.param_groups]

    def new_episodes():
        for piece in (batcher, scaler):
            if piece is not None:
                piece.clear()

    with Trainer(recipe, cfg, eval_env=eval_env, eval_policy=eval_policy, video_fps=15 if atari else 30,
                 before_eval=lambda: sync_obs_norm(env, eval_env), on_new_episodes=new_episodes) as tr:
        tr.track(loss=loss_module, optim=optim, obs_norm=find_transform(env, RunningObsNorm), reward_norm=scaler)
        collector = Collector(env, actor, frames_per_batch=cfg.frames_per_batch, total_frames=-1,
                              auto_register_policy_transforms=False)
        for data in tr.batches(collector):
            if scaler is not None:  # the learning reward; episode_reward (what we report) stays raw
                data["next", "reward"] = scaler(data["next", "reward"], data["next", "done"])
            if batcher is not None:
                data = batcher.add(data)  # whole episodes only; the rest waits for the next batch
                if data is None:
                    continue
            if atari:
                data["next", "end_of_life"] = data["next", "done"] | data["next", "life_lost"]
            if before_update is not None:
                before_update(cfg, loss_module, tr.frames)
            if cfg.lr_anneal:
                for group, lr in zip(optim.param_groups, base_lrs):
                    group["lr"] = lr * max(0.0, 1.0 - tr.frames / cfg.total_frames)
            for epoch in range(cfg.epochs):
                if epoch == 0 or cfg.recompute_advantage:
                    with torch.no_grad():
                        estimate(cfg, data, loss_module)  # A_t and the value targets, with the current V
                        if cfg.normalize_advantage:
                            data["advantage"] = normalize(data["advantage"])
                    flat = data.reshape(-1)
                for batch in minibatches(flat, cfg.minibatch_size):
                    # ---- the update: θ ← θ − lr ∇θ loss(θ) on a minibatch ----------------------------
                    losses = loss_module(batch)
                    loss = sum(v for k, v in losses.items() if k.startswith("loss_"))
                    tr.check_finite(loss)
                    optim.zero_grad()
                    loss.backward()
                    if cfg.max_grad_norm is not None:
                        torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
                    optim.step()
                    tr.updates += 1
            tr.log({f"train/{k}": float(v.detach()) for k, v in losses.items() if v.numel() == 1})
        return tr.finish()
