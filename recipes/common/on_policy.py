"""The on-policy loop every Part III recipe shares: act with π_θ, estimate advantages A_t, step θ along
a policy-gradient loss, repeat. A recipe supplies its loss and its advantage estimate; this file the rest.

    for each batch of N envs × T steps acted by π_θ (or of whole episodes, for Monte Carlo returns):
        update_on_batch:
            estimate A_t and the value targets        (the recipe's `estimate`; default: the loss's GAE)
            for each epoch, for each minibatch:       (1 × 1 for REINFORCE/actor-critic; PPO: several)
                θ ← θ − lr ∇ loss                     (the recipe's loss: REINFORCE, A2C or clipped PPO)

Components are plain function arguments of train(): make_env, make_networks, make_loss, make_optimizer,
make_collector, estimate. update_on_batch is importable on its own (a learner that receives batches from
elsewhere, e.g. Ray actors, calls it as is).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import gymnasium as gym
import torch

from envs.errors import ConfigError
from envs.gym_envs import SIZED, action_space, find_transform, is_atari, is_mujoco, make_gym_env, sync_obs_norm
from envs.obs_norm import RunningObsNorm
from modules.episodes import EpisodeBatcher
from modules.pg_losses import ReturnScaler
from modules.policies import make_actor_critic, sampling_policy
from recipes.common.collector_source import CollectorSource, ReturnEvaluator
from recipes.common.config import check_int, check_positive, check_unit
from recipes.common.device import resolve_device, to_device
from recipes.common.fast_path import FastPathOption
from recipes.common.learning import LearningConfig, Trainer, anneal_lr, gradient_step
from recipes.common.seeding import seed_everything


@dataclass
class PGConfig(FastPathOption, LearningConfig):
    """Options of every policy-gradient recipe."""

    env: str = "CartPole-v1"
    """gymnasium id: CartPole-v1, Acrobot-v1, a MuJoCo task (HalfCheetah-v5, InvertedPendulum-v5, Ant-v5, ...), an
    ALE id, or deep-sea (envs/deep_sea.py)"""
    size: int | None = None
    """grid size N of deep-sea (default 10); only deep-sea takes one"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: settings that learn in minutes on a CPU; book: the book's settings for every option not given (listed
    below)"""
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
    value_loss: Literal["l2", "huber"] = "l2"
    """the value loss: (V_w(s_t) − target)² (the book's), or Huber (quadratic within 1, linear beyond: the critic's
    gradient stays bounded when returns are large)"""
    normalize_advantage: bool = True
    """standardise A_t over each batch (mean 0, std 1)"""
    recompute_advantage: bool = False
    """re-estimate A_t with the updated V before each epoch after the first (default: once per batch)"""
    max_grad_norm: float | None = 0.5
    """clip the gradient norm (none: no clipping)"""
    obs_norm: Literal["auto", "on", "off"] = "auto"
    """normalise observations by running mean/std, clipped to ±10 (auto: on for MuJoCo tasks); evaluation uses the
    training statistics, frozen"""
    reward_norm: bool = False
    """scale rewards by the running std of the discounted return (as gymnasium's NormalizeReward; MuJoCo PPO)"""
    lr_anneal: bool = True
    """decay the learning rates linearly to 0 over total_frames (the book: constant), so the final policy is a
    settled one"""
    eval_sample: bool = False
    """evaluate by sampling a ~ π(·|s) (default: deterministic, the most likely action or the Gaussian mean μ)"""
    sticky_actions: float = 0.0
    """Atari: probability of repeating the previous action (0 = the book's NoFrameskip-v4)"""
    total_frames: int = 200_000
    eval_every: int = 10_000

    def validate(self) -> None:
        super().validate()
        self.check_fast_path()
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
        if self.size is not None:
            check_int(self, "size", lo=2)
            if self.env not in SIZED:
                raise ConfigError("size", self.size, f"only {' / '.join(SIZED)} take a size; {self.env} does not")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ConfigError("hidden", self.hidden, "must be one or more positive layer sizes, e.g. --hidden 64 64")

    @property
    def frames_per_batch(self) -> int:
        return self.num_envs * self.rollout_len


# The book's REINFORCE settings (9.3 and 9.4, with or without the baseline): 1 env, 1M steps.
BOOK_REINFORCE = dict(num_envs=1, lr=2e-4, value_lr=5e-4, hidden=(64, 64), activation="relu", discount_weight=True,
                      normalize_advantage=False, max_grad_norm=None, rollout_len=64, total_frames=1_000_000,
                      eval_every=20_000, lr_anneal=False)


@dataclass
class MonteCarloPGConfig(PGConfig):
    """Options of the Monte Carlo policy gradients (REINFORCE, with or without a baseline)."""

    discount_weight: bool = True
    """weight step t by γ^t, as the book's pseudocode (--no-discount-weight: G_t alone, the common practice)"""
    lr: float = 2e-3
    rollout_len: int = 128

    PRESETS: ClassVar = {"book": {"any env": BOOK_REINFORCE}}

    def env_family(self) -> str:
        return "any env"


VALUE_LOSS = {"l2": "l2", "huber": "smooth_l1"}  # --value-loss → TorchRL's loss_critic_type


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


# --- components: each is a one-line swap --------------------------------------------------------------
def env_kwargs(cfg: PGConfig) -> dict:
    """What the env's constructor takes from the options (deep-sea's --size)."""
    return {} if cfg.size is None else {"size": cfg.size}


def make_env(cfg: PGConfig, *, train: bool = True, **options):
    """The training envs (num_envs, batched) or the evaluation envs (eval_episodes; raw Atari scores);
    ``options`` go to make_gym_env (e.g. the Atari episode rules of PPO+RND)."""
    options = dict(sticky_actions=cfg.sticky_actions, obs_norm=uses_obs_norm(cfg), env_kwargs=env_kwargs(cfg)) | options
    if train:
        return make_gym_env(cfg.env, num_envs=cfg.num_envs, seed=cfg.seed, **options)
    return make_gym_env(cfg.env, num_envs=cfg.eval_episodes, seed=cfg.seed + 1, train=False, render=cfg.save_video,
                        **options)


def make_networks(cfg: PGConfig, env, *, critic: bool = True):
    """π_θ(a|s) and V_w(s) (None without a critic), from the env's specs."""
    return make_actor_critic(env, hidden=cfg.hidden, activation=cfg.activation, shared=cfg.shared, critic=critic)


def make_optimizer(cfg: PGConfig, loss_module, actor, critic) -> torch.optim.Optimizer:
    """Adam over every parameter the loss module owns, with the book's two learning rates when π and V are
    separate networks (V_w at value_lr; π_θ and any other trainable module of the loss at lr)."""
    seen: set[int] = set()

    def fresh(module) -> list:  # (frozen parameters, e.g. RND's target network, are not optimised)
        if module is None:
            return []
        params = [p for p in module.parameters() if id(p) not in seen and p.requires_grad]
        seen.update(id(p) for p in params)
        return params

    actor_params, critic_params = fresh(actor), fresh(critic)
    groups = [{"params": actor_params + fresh(loss_module), "lr": cfg.lr}]
    if critic_params:
        groups.append({"params": critic_params, "lr": cfg.lr if cfg.shared else cfg.value_lr})
    return torch.optim.Adam(groups, fused=True)  # fused: one kernel for all tensors, not one per tensor


def make_eval_policy(cfg: PGConfig, actor):
    """How evaluations act: the most likely action / the Gaussian mean, or a ~ π(·|s) with --eval-sample."""
    return sampling_policy(actor) if cfg.eval_sample else actor


def make_collector(cfg: PGConfig, env, policy, on_restart=()):
    """The data source: a TorchRL Collector, num_envs × T frames per batch (acting on --device)."""
    return CollectorSource(env, policy, frames_per_batch=cfg.frames_per_batch, seed=cfg.seed, on_restart=on_restart,
                           device=resolve_device(cfg.device))


def estimate_advantage(cfg: PGConfig, data, loss) -> None:
    """A_t by the loss's value estimator (GAE(γ, λ) for A2C and PPO) and value_target = A_t + V_w(s_t): a
    terminated step does not bootstrap, a truncated one does."""
    loss.value_estimator(data)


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


def update_on_batch(cfg: PGConfig, data, loss_module, optim, *, estimate=estimate_advantage, check=None,
                    shard: tuple[int, int] | None = None) -> dict:
    """K = cfg.epochs passes over one batch: A_t estimated (again before each epoch with
    --recompute-advantage), then a gradient step per minibatch. ``check(loss)`` may stop the run (the NaN
    guard). ``shard=(rank, k)``: this learner takes every k-th frame of each minibatch (data parallelism,
    recipes/common/ray_learners.py; the gradients are averaged over the k learners as they are computed).
    Returns the last minibatch's losses and the number of gradient steps taken."""
    params = [p for group in optim.param_groups for p in group["params"]]
    steps = 0
    for epoch in range(cfg.epochs):
        if epoch == 0 or cfg.recompute_advantage:
            with torch.no_grad():
                estimate(cfg, data, loss_module)  # A_t and the value targets, with the current V
                if cfg.normalize_advantage:
                    data["advantage"] = normalize(data["advantage"])
            flat = data.reshape(-1)
            keys = getattr(loss_module, "minibatch_keys", lambda: None)()
            if keys is not None:  # (a loss that says what it reads: only those are indexed per minibatch)
                flat = flat.select(*keys, strict=False)  # (a missing key: the loss's own error)
        for batch in minibatches(flat, cfg.minibatch_size):
            if shard is not None:
                batch = batch[shard[0]::shard[1]]
            # ---- the update: θ ← θ − lr ∇θ loss(θ) on a minibatch ----------------------------
            losses = loss_module(batch)
            loss = sum(v for k, v in losses.items() if k.startswith("loss_"))
            if check is not None:
                check(loss)
            gradient_step(optim, loss, params, cfg.max_grad_norm)
            steps += 1
    return {"losses": {k: float(v.detach()) for k, v in losses.items() if v.numel() == 1}, "steps": steps}


def train(cfg: PGConfig, *, recipe: str, make_loss, estimate=estimate_advantage, episodes: bool = False,
          critic: bool = True, continuous_only: bool = False, before_update=None, prepare=None, curves=(),
          make_env=make_env,
          make_networks=make_networks, make_optimizer=make_optimizer, make_collector=make_collector) -> dict:
    """Trains and returns the summary.

    ``make_loss(cfg, actor, critic)`` builds the loss module; ``estimate(cfg, data, loss)`` writes ``advantage``
    (and ``value_target``) into a batch under no_grad; ``episodes`` gives batches of whole episodes (Monte
    Carlo returns); ``critic=False``: no V_w; ``before_update(cfg, loss, frames)`` sets schedules (PPO's clip ε);
    ``prepare(cfg, data, loss)`` adds what the update needs to each batch (PPO+RND: the intrinsic reward);
    ``curves``: logged metrics drawn in training_curves.png."""
    cfg.validate()
    require_action_space(cfg.env, recipe, continuous_only=continuous_only)
    seed_everything(cfg.seed)
    atari = is_atari(cfg.env)
    device = resolve_device(cfg.device)  # θ, w and the updates; the envs step on the CPU
    env, eval_env = make_env(cfg), make_env(cfg, train=False)

    actor, value = make_networks(cfg, env, critic=critic)  # π_θ(a|s), V_w(s)
    actor.to(device)  # before the loss is built, so that the loss's parameters are the acting policy's
    if value is not None:
        value.to(device)
    loss_module = make_loss(cfg, actor, value).to(device)  # (and what else the loss owns, e.g. RND's networks)
    if atari and hasattr(loss_module, "set_keys"):  # TorchRL losses: a lost life ends the episode for learning
        loss_module.set_keys(done="end_of_life", terminated="life_lost")  # (only); the score counts whole games
    optim = make_optimizer(cfg, loss_module, actor, value)
    eval_policy = make_eval_policy(cfg, actor)
    batcher = EpisodeBatcher() if episodes else None
    scaler = ReturnScaler(cfg.gamma) if cfg.reward_norm else None
    base_lrs = [group["lr"] for group in optim.param_groups]
    evaluate = ReturnEvaluator(eval_policy, eval_env, episodes=cfg.eval_episodes, seed=cfg.seed, video=cfg.save_video,
                               before=lambda: sync_obs_norm(env, eval_env), device=device)

    with Trainer(recipe, cfg, evaluate=evaluate, video_fps=15 if atari else 30, curves=curves) as tr:
        # an env restarted at a resume (one that cannot be saved) drops the unfinished episodes and returns
        source = make_collector(cfg, env, actor, on_restart=[p.clear for p in (batcher, scaler) if p is not None])
        tr.track(policy=actor, loss=loss_module, optim=optim, obs_norm=find_transform(env, RunningObsNorm),
                 reward_norm=scaler, episodes=batcher, source=source)
        tr.choose_paths(collection=source, loss=loss_module, evaluation=evaluate)  # --fast-path, once

        def count_step(loss):  # the NaN guard, then one more gradient step
            tr.check_finite(loss)
            tr.updates += 1

        for data in tr.batches(source):
            if scaler is not None:  # the learning reward; episode_reward (what we report) stays raw
                data["next", "reward"] = scaler(data["next", "reward"], data["next", "done"])
            if batcher is not None:
                data = batcher.add(data)  # whole episodes only; the rest waits for the next batch
                if data is None:
                    continue
            if atari:
                data["next", "end_of_life"] = data["next", "done"] | data["next", "life_lost"]
            data = to_device(data, device)
            if prepare is not None:
                prepare(cfg, data, loss_module)
            if before_update is not None:
                before_update(cfg, loss_module, tr.frames)
            if cfg.lr_anneal:
                anneal_lr(optim, base_lrs, tr.frames, cfg.total_frames)
            out = update_on_batch(cfg, data, loss_module, optim, estimate=estimate, check=count_step)
            tr.log({f"train/{k}": v for k, v in out["losses"].items()})
        return tr.finish()
