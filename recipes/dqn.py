"""Chapter 7: deep Q-learning, from naive online updates to DQN (replay memory D + target network θ⁻).

    python -m recipes.dqn                                          # DQN on CartPole-v1, CPU settings
    python -m recipes.dqn --no-replay --no-target-network          # 7.4 naive deep Q-learning
    python -m recipes.dqn --no-target-network                      # 7.5 with experience replay only
    python -m recipes.dqn --no-replay                              # 7.6 with a target network only
    python -m recipes.dqn --preset book                            # the book's settings: 1M steps, 50 evaluations
    python -m recipes.dqn --env ALE/Pong-v5 --preset book          # the book's Atari DQN (Nature CNN, replay 1M)

Algorithm (book 7.6), with y = r + γ (1 − terminated) max_a' Q(s', a'; θ⁻):
    for each step: a ~ ε-greedy(Q(s, ·; θ)); store (s, a, r, s') in D
    every `update_every` steps: sample a minibatch from D; θ ← θ − lr ∇θ (y − Q(s, a; θ))²
    every C updates: θ⁻ ← θ
    lr decays linearly to 0 over the run (--no-lr-anneal: constant, as the book), so the final θ is a settled one

Variants swap one component (see double_dqn.py, prioritized_dqn.py, dueling_dqn.py, linear_q.py):
    train(cfg, make_env=..., make_network=..., make_loss=..., make_buffer=..., make_optimizer=...,
          make_collector=..., draw_minibatches=...)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import torch
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from envs.errors import ConfigError
from envs.gym_envs import ATARI_FRAME_SKIP, is_atari, make_gym_env, obs_dim, require_discrete
from modules.dqn_loss import LeanDQNLoss
from modules.exploration import decay_epsilon
from modules.networks import mlp_q_net, nature_cnn
from modules.policies import epsilon_greedy, epsilon_greedy_eval, q_value_actor
from recipes.common.collector_source import CollectorSource, ReturnEvaluator
from recipes.common.config import check_int, check_positive, check_unit, main
from recipes.common.device import resolve_device, to_device
from recipes.common.fast_path import FastPathOption
from recipes.common.learning import Attributes, LearningConfig, Trainer, anneal_lr, gradient_step
from recipes.common.seeding import seed_everything


# The book's settings (book.md, chapter 7). Atari counts agent steps; one step is 4 emulator frames.
BOOK_CLASSIC = dict(num_envs=1, lr=2.5e-4, batch_size=32, buffer_size=100_000, learning_starts=10_000, hidden=(64, 64),
                    update_every=2, frames_per_batch=2, target_update_every=200, epsilon_end=0.01,
                    epsilon_decay_frames=100_000, max_grad_norm=None, total_frames=1_000_000, eval_every=20_000,
                    eval_epsilon=0.01, loss="l2", lr_anneal=False)  # (the naive variants evaluate with ε 0.05)
BOOK_ATARI = dict(num_envs=1, lr=2.5e-4, batch_size=32, buffer_size=1_000_000, learning_starts=50_000,
                  update_every=4, frames_per_batch=4, target_update_every=2_500, epsilon_end=0.1,
                  epsilon_decay_frames=1_000_000, max_grad_norm=None, total_frames=50_000_000 // ATARI_FRAME_SKIP,
                  eval_every=250_000, checkpoint_every=250_000, checkpoint_buffer=False, buffer_storage="memmap",
                  eval_epsilon=0.01, loss="l2", lr_anneal=False)



@dataclass
class Config(FastPathOption, LearningConfig):
    env: str = "CartPole-v1"
    """gymnasium id with discrete actions: CartPole-v1, MountainCar-v0, Acrobot-v1, or any ALE id (ALE/Pong-v5, ...)"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: settings that learn CartPole in minutes; book: the book's settings for this env (classic or Atari)
    for every option not given (listed below)"""
    replay: bool = True
    """experience replay D (--no-replay: learn online from the latest transitions, book 7.4/7.6)"""
    target_network: bool = True
    """target network θ⁻ for y (--no-target-network: bootstrap from θ itself, book 7.4/7.5)"""
    gamma: float = 0.99
    """discount factor γ"""
    lr: float = 2.3e-3
    """Adam learning rate"""
    lr_anneal: bool = True
    """decay the learning rate linearly to 0 over total_frames (the book: constant), so the final network is a
    settled one"""
    loss: Literal["l2", "huber"] = "l2"
    """the TD loss on δ = y − Q(s, a; θ): l2 (δ², the book's) or huber (δ² near 0, |δ| beyond 1: one large δ
    cannot throw θ far)"""
    loss_impl: Literal["lean", "torchrl"] = "lean"
    """lean: modules/dqn_loss.LeanDQNLoss, TorchRL's DQNLoss computed on tensors without its per-update batch
    clone and parameter swaps: bit-equal losses, gradients and priorities, a gradient step faster; torchrl: DQNLoss
    as is"""
    batch_size: int = 64
    """minibatch size sampled from D"""
    buffer_size: int = 100_000
    """capacity of D in transitions"""
    buffer_storage: Literal["memory", "memmap"] = "memory"
    """where D lives: memory, or memmap files under <run-dir>/replay (for buffers larger than RAM)"""
    learning_starts: int = 1_000
    """transitions in D before the first update; ε starts decaying after them"""
    update_every: int = 4
    """environment frames per gradient update (frames_per_batch / update_every updates per batch)"""
    frames_per_batch: int = 256
    """frames collected between update phases (a multiple of num_envs and of update_every)"""
    target_update_every: int = 64
    """C: copy θ into θ⁻ every C gradient updates"""
    epsilon_start: float = 1.0
    """ε of the behaviour policy at the start"""
    epsilon_end: float = 0.04
    """ε after the decay"""
    epsilon_decay_frames: int = 8_000
    """frames over which ε falls linearly from epsilon_start to epsilon_end"""
    eval_epsilon: float = 0.0
    """ε of the evaluation policy (0: greedy; the book evaluates with 0.01 or 0.05)"""
    hidden: tuple[int, ...] = (256, 256)
    """hidden layer sizes of the MLP Q-network (classic control; the book uses 64 64)"""
    max_grad_norm: float | None = 10.0
    """clip the gradient norm (none: no clipping, as in the book)"""
    sticky_actions: float = 0.0
    """Atari: probability of repeating the previous action (0 = the book's NoFrameskip-v4; ALE v5 default 0.25)"""
    total_frames: int = 60_000
    eval_every: int = 4_000

    PRESETS: ClassVar = {"book": {"classic control": BOOK_CLASSIC, "Atari": BOOK_ATARI}}

    def env_family(self) -> str:
        return "Atari" if is_atari(self.env) else "classic control"

    def preset_values(self) -> dict:
        values = super().preset_values()
        if self.preset == "book" and not is_atari(self.env) and not (self.replay and self.target_network):
            values = {**values, "eval_epsilon": 0.05}  # the book evaluates the naive variants with ε 0.05
        return values

    def validate(self) -> None:
        super().validate()
        self.check_fast_path()
        check_unit(self, "gamma")
        check_unit(self, "epsilon_start")
        check_unit(self, "epsilon_end")
        check_unit(self, "eval_epsilon")
        check_unit(self, "sticky_actions")
        check_positive(self, "lr")
        for name in ("batch_size", "buffer_size", "update_every", "frames_per_batch", "target_update_every",
                     "epsilon_decay_frames"):
            check_int(self, name)
        check_int(self, "learning_starts", lo=0)
        if self.epsilon_end > self.epsilon_start:
            raise ConfigError("epsilon_end", self.epsilon_end, f"must be <= --epsilon-start {self.epsilon_start}")
        for name in ("num_envs", "update_every"):
            if self.frames_per_batch % getattr(self, name):
                raise ConfigError("frames_per_batch", self.frames_per_batch,
                                  f"must be a multiple of --{name.replace('_', '-')} {getattr(self, name)}")
        if self.max_grad_norm is not None:
            check_positive(self, "max_grad_norm")


# Keys stored in D besides the observation: DQNLoss reads action, reward, done/terminated (life_lost on Atari).
KEEP = ("action", ("next", "reward"), ("next", "done"), ("next", "terminated"), ("next", "truncated"),
        ("next", "life_lost"))


LOSS_FUNCTION = {"l2": "l2", "huber": "smooth_l1"}  # --loss → DQNLoss's loss_function


# --- components: each is a one-line swap for a variant ------------------------------------------
def make_network(cfg: Config, env, num_actions: int) -> torch.nn.Module:
    """Q(s, ·; θ): Nature CNN on Atari frames, MLP otherwise."""
    return nature_cnn(num_actions) if is_atari(cfg.env) else mlp_q_net(obs_dim(env), num_actions, cfg.hidden)


def make_loss(cfg: Config, actor: QValueActor, double_dqn: bool = False) -> DQNLoss:
    """L(y − Q(s, a; θ)) with y = r + γ (1 − terminated) max_a' Q(s', a'; θ⁻); L = δ² or Huber (--loss)."""
    loss_cls = LeanDQNLoss if cfg.loss_impl == "lean" else DQNLoss
    return loss_cls(actor, loss_function=LOSS_FUNCTION[cfg.loss], delay_value=cfg.target_network or double_dqn,
                    double_dqn=double_dqn)


def make_env(cfg: Config, *, train: bool = True):
    """The training envs (num_envs, batched) or the evaluation envs (eval_episodes; raw Atari scores)."""
    if train:
        return make_gym_env(cfg.env, num_envs=cfg.num_envs, seed=cfg.seed, sticky_actions=cfg.sticky_actions)
    return make_gym_env(cfg.env, num_envs=cfg.eval_episodes, seed=cfg.seed + 1, train=False,
                        sticky_actions=cfg.sticky_actions, render=cfg.save_video)


def replay_storage(cfg: Config, run_dir):
    """Where D lives: in memory, or memmap files under <run-dir>/replay."""
    if cfg.buffer_storage == "memmap":
        return LazyMemmapStorage(cfg.buffer_size, scratch_dir=run_dir / "replay", existsok=True)
    return LazyTensorStorage(cfg.buffer_size)


def make_buffer(cfg: Config, run_dir):
    """D: uniform replay (Atari stores each 84×84 frame once, rebuilding the 4-frame stacks when sampling)."""
    if is_atari(cfg.env):
        from modules.frame_replay import FrameStackReplay

        return FrameStackReplay(cfg.buffer_size, cfg.num_envs, batch_size=cfg.batch_size,
                                scratch_dir=run_dir / "replay" if cfg.buffer_storage == "memmap" else None)
    return TensorDictReplayBuffer(storage=replay_storage(cfg, run_dir))  # minibatch sizes given at sampling


def draw_minibatches(buffer, batch_size: int, k: int):
    """k minibatches from D for k consecutive updates, drawn in one call: D does not change between the updates,
    and one call costs what one minibatch costs (prioritized replay draws one per update instead)."""
    return buffer.sample(batch_size * k).split(batch_size)


def make_actor(cfg: Config, env, num_actions: int, make_network=make_network) -> QValueActor:
    """a = argmax_a Q(s, a; θ), Q(s, ·; θ) from ``make_network`` on the observation (Atari: the frame stack)."""
    in_key = "pixels" if is_atari(cfg.env) else "observation"
    return q_value_actor(make_network(cfg, env, num_actions), env.action_spec, in_key)


def make_eval_policy(cfg: Config, actor, eval_env):
    """How evaluations act: greedily, or ε-greedily with --eval-epsilon (the book evaluates with 0.01 or 0.05)."""
    if not cfg.eval_epsilon:
        return actor
    eval_explore = EGreedyModule(eval_env.action_spec, eps_init=cfg.eval_epsilon, eps_end=cfg.eval_epsilon).to(
        resolve_device(cfg.device))  # where the actor's output is, as the behaviour policy's ε-greedy
    return epsilon_greedy_eval(actor, eval_explore)


def make_collector(cfg: Config, env, policy, on_restart=()):
    """The data source: a TorchRL Collector, frames_per_batch frames per batch (acting on --device)."""
    return CollectorSource(env, policy, frames_per_batch=cfg.frames_per_batch, seed=cfg.seed, on_restart=on_restart,
                           device=resolve_device(cfg.device))


def make_optimizer(cfg: Config, params) -> torch.optim.Optimizer:
    return torch.optim.Adam(params, lr=cfg.lr, fused=True)  # fused: one kernel for all tensors, not one per tensor


def train(cfg: Config, *, recipe: str = "dqn", make_env=make_env, make_network=make_network, make_loss=make_loss,
          make_buffer=make_buffer, make_optimizer=make_optimizer, make_collector=make_collector,
          draw_minibatches=draw_minibatches, after_update=None) -> dict:
    """Trains and returns the summary. A variant swaps components; ``after_update(cfg, buffer, sample, frames)``
    runs after each gradient step (PER updates priorities there)."""
    cfg.validate()
    num_actions = require_discrete(cfg.env, recipe)
    seed_everything(cfg.seed)
    atari = is_atari(cfg.env)
    device = resolve_device(cfg.device)  # θ, θ⁻ and the updates; the envs step on the CPU
    env, eval_env = make_env(cfg), make_env(cfg, train=False)

    in_key = "pixels" if atari else "observation"
    actor = make_actor(cfg, env, num_actions, make_network).to(device)  # a = argmax_a Q(s, a; θ)
    explore = EGreedyModule(env.action_spec, eps_init=cfg.epsilon_start, eps_end=cfg.epsilon_end,
                            annealing_num_steps=cfg.epsilon_decay_frames).to(device)
    policy = epsilon_greedy(actor, explore)  # behaviour policy: ε-greedy
    eval_policy = make_eval_policy(cfg, actor, eval_env)
    loss_module = make_loss(cfg, actor)
    loss_module.make_value_estimator(gamma=cfg.gamma)
    if atari:  # losing a life ends the episode for learning only; the score counts whole games
        loss_module.set_keys(terminated="life_lost")
    # θ⁻ ← θ every C updates (TorchRL's HardUpdate copies every interval + 1 steps)
    target_sync = HardUpdate(loss_module, value_network_update_interval=cfg.target_update_every - 1) \
        if cfg.target_network else None
    optim = make_optimizer(cfg, loss_module.parameters())
    base_lrs = [group["lr"] for group in optim.param_groups]
    evaluate = ReturnEvaluator(eval_policy, eval_env, episodes=cfg.eval_episodes, seed=cfg.seed, video=cfg.save_video,
                               device=device)

    with Trainer(recipe, cfg, evaluate=evaluate, video_fps=15 if atari else 30) as tr:
        buffer = make_buffer(cfg, tr.dir) if cfg.replay else None  # D
        source = make_collector(cfg, env, policy)
        tr.track(policy=actor, loss=loss_module, optim=optim, explore=explore, buffer=buffer, source=source,
                 target_sync=Attributes(target_sync, "counter") if target_sync else None)
        tr.choose_paths(collection=source, loss=loss_module, evaluation=evaluate)  # --fast-path, once
        updates_per_batch = cfg.frames_per_batch // cfg.update_every if cfg.replay else 1
        for data in tr.batches(source):
            data = data.select(*KEEP, in_key, ("next", in_key), strict=False)  # what D needs (Atari: 7 KB/step)
            if buffer is not None:
                buffer.extend(data if atari else data.reshape(-1))  # store (s, a, r, s') in D
            ready = len(buffer) >= cfg.learning_starts if buffer is not None else tr.frames >= cfg.learning_starts
            if not ready:
                continue
            decay_epsilon(explore, data.numel())  # ε decays once learning has started
            if cfg.lr_anneal:
                anneal_lr(optim, base_lrs, tr.frames, cfg.total_frames)
            batches = draw_minibatches(buffer, cfg.batch_size, updates_per_batch) if buffer is not None else [
                data.reshape(-1)]  # no replay: learn from the latest transitions
            for sample in batches:
                sample = to_device(sample, device)
                # ---- the update: θ ← θ − lr ∇θ (y − Q(s, a; θ))² on a minibatch ----------------------
                loss = loss_module(sample)["loss"]
                tr.check_finite(loss)
                gradient_step(optim, loss, loss_module.parameters(), cfg.max_grad_norm)
                if target_sync is not None:
                    target_sync.step()
                if after_update is not None:
                    after_update(cfg, buffer, sample, tr.frames)
                tr.updates += 1
            tr.log({"train/loss": loss.item(), "train/epsilon": explore.eps.item()})
        return tr.finish()


if __name__ == "__main__":
    main(Config, train, description=__doc__)
