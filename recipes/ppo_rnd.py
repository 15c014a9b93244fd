"""Chapter 13: curiosity-driven exploration, PPO + random network distillation (RND).

    python -m recipes.ppo_rnd --env deep-sea --size 16      # DeepSea 16×16: RND finds the reward, plain PPO does not
    python -m recipes.ppo --env deep-sea --size 16          # plain PPO on the same env, for the comparison
    python -m recipes.ppo_rnd --preset book                 # the book's Montezuma's Revenge settings

Algorithm (book 13), ppo.py plus the RND parts; every T steps of each env acted by π_θ_old:
    r_int(s') = ‖f̂(s') − f(s')‖² / σ_R            novelty: the predictor f̂ has not yet learned the random net f
    A_ext = GAE(γ_ext, λ) on r_ext with V_ext     episodic
    A_int = GAE(γ_int, λ) on r_int with V_int     non-episodic: curiosity does not stop at an episode's end
    A_t = c_ext A_ext + c_int A_int               (book: 2 and 1; no standardisation)
    for K epochs, for each minibatch:
        loss = L^CLIP(A_t) − c_H H(π) + c_V [(V_ext − G_ext)² + (V_int − G_int)²] + mean ‖f̂(s') − f(s')‖²

The observation statistics of f's input start from the first batch (acted by the near-uniform first policy: the
book's random warm-up steps) and then follow every batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from envs.errors import ConfigError
from envs.gym_envs import check_env_id, is_atari
from modules.policies import make_actor_critic, orthogonal_mlp
from modules.rnd import REWARD_NORMS, RNDReward, rnd_cnn, rnd_mlp
from modules.rnd_ppo import RNDPPOLoss, book_atari_actor_critic, estimate_two_streams, two_head_critic
from recipes import distributed_ppo, ppo
from recipes.common.config import RunConfig, check_int, check_unit, main
from recipes.common import on_policy
from recipes.common.on_policy import env_kwargs, update_on_batch
from recipes.common.on_policy import train as train_on_policy

BOOK_ENV = "ALE/MontezumaRevenge-v5"
LOCAL_ENVS = 32  # --num-envs without Ray actors
# The book's Montezuma's Revenge settings (its 32 actors × 128 steps; here num_envs envs in this process)
BOOK_ATARI = dict(num_envs=32, rollout_len=128, minibatch_size=1024, epochs=4, lr=1e-4, value_lr=1e-4, gamma=0.999,
                  gamma_int=0.99, gae_lambda=0.95, value_coef=0.5, entropy_coef=0.001, clip_epsilon=0.1,
                  clip_epsilon_end=0.1, c_ext=2.0, c_int=1.0, normalize_advantage=False, sticky_actions=0.25,
                  int_reward_norm="running", lr_anneal=False, max_grad_norm=None, total_frames=630_784_000 // 4,
                  eval_every=1_000_000, checkpoint_every=1_000_000)
BOOK_VECTOR = {k: v for k, v in BOOK_ATARI.items() if k not in ("sticky_actions", "total_frames", "eval_every",
                                                                 "checkpoint_every")}


@dataclass
class Config(distributed_ppo.Config):
    num_actors: int = 0
    """N: Ray actors, chapter 12's, each stepping --envs-per-actor envs with a policy copy (the book: 32 × 1); 0: no
    Ray, this process steps --num-envs envs"""
    envs_per_actor: int = 1
    num_envs: int | None = None
    """training envs (default 32); with Ray actors always num_actors × envs_per_actor (set from them)"""
    env: str = "deep-sea"
    """deep-sea (--size N), a gymnasium id with vector observations, or an ALE id (e.g. ALE/MontezumaRevenge-v5)"""
    preset: Literal["cpu", "book"] = "cpu"
    """cpu: settings that solve DeepSea on a CPU in minutes; book: the book's Montezuma settings (32 envs × 128
    steps, lr 1e-4, γ_ext 0.999, fixed ε 0.1) on ALE/MontezumaRevenge-v5 unless --env names another env"""
    gamma: float = 0.99
    """γ_ext: discount of the extrinsic (episodic) stream"""
    gamma_int: float = 0.99
    """γ_int: discount of the intrinsic (non-episodic) stream"""
    c_ext: float = 2.0
    """weight of A_ext in A_t"""
    c_int: float = 1.0
    """weight of A_int in A_t"""
    int_reward_norm: Literal["running", "batch"] = "running"
    """divide r_int by the std of the discounted intrinsic return over the whole run (running: the book's) or over
    the current batch (batch: keeps the bonus's scale when early errors were large)"""
    normalize_advantage: bool = False
    rollout_len: int = 16
    minibatch_size: int | None = 128
    epochs: int = 4
    lr: float = 1e-3
    entropy_coef: float = 0.0
    clip_epsilon: float = 0.2
    clip_epsilon_end: float = 0.2
    lr_anneal: bool = False
    total_frames: int = 100_000  # a margin over what RND needs to first solve DeepSea 16
    eval_every: int = 10_000

    PRESETS: ClassVar = {"book": {"Atari": BOOK_ATARI, "vector": BOOK_VECTOR}}

    def __post_init__(self) -> None:
        if self.preset == "book" and "env" not in self.__dict__.get("_passed", ()):
            self.env = BOOK_ENV  # --preset book alone is the book's experiment
        RunConfig.__post_init__(self)  # the preset's values for the options not given
        if self.num_envs is None:
            self.num_envs = self.num_actors * self.envs_per_actor if self.num_actors else LOCAL_ENVS

    def preset_values(self) -> dict:  # (chapter 12's budget per actor does not apply: the book's RND counts frames)
        return {k: v for k, v in RunConfig.preset_values(self).items() if k != "num_envs" or not self.num_actors}

    def env_family(self) -> str:
        return "Atari" if is_atari(self.env) else "vector"

    def validate(self) -> None:
        check_int(self, "num_actors", lo=0)
        if self.num_actors:  # chapter 12's checks (envs, learners), then PPO's
            super().validate()
        else:
            ppo.Config.validate(self)
            check_int(self, "num_envs")
        check_unit(self, "gamma_int")
        for name in ("c_ext", "c_int"):
            if not getattr(self, name) >= 0:
                raise ConfigError(name, getattr(self, name), "must be >= 0")
        if self.int_reward_norm not in REWARD_NORMS:
            raise ConfigError("int_reward_norm", self.int_reward_norm, f"one of {', '.join(REWARD_NORMS)}")


# --- components ---------------------------------------------------------------------------------
def make_networks(cfg: Config, env, *, critic: bool = True):
    """π_θ(a|s) and the two value heads V_ext, V_int (Atari: the book's CNN, shared; vector envs: two MLPs)."""
    if "pixels" in env.observation_spec.keys():
        actor, critic_heads = book_atari_actor_critic(env)
        return actor, critic_heads if critic else None
    actor, _ = make_actor_critic(env, hidden=cfg.hidden, activation=cfg.activation, critic=False)
    if not critic:  # (Ray actors hold the policy only)
        return actor, None
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    return actor, two_head_critic(orthogonal_mlp(obs_dim, cfg.hidden, cfg.activation), cfg.hidden[-1])


MONTEZUMA_RULES = dict(noop_max=0, max_episode_frames=18_000)  # the book's RND envs: no no-ops, 18,000-frame episodes


def make_env(cfg: Config, *, train: bool = True):
    """The envs of on_policy.make_env; Atari with the book's RND episode rules (sticky actions: --sticky-actions)."""
    return on_policy.make_env(cfg, train=train, **(MONTEZUMA_RULES if is_atari(cfg.env) else {}))


def make_rnd(cfg: Config) -> RNDReward:
    """f, f̂ and the normalisers: the book's CNNs on the last Atari frame, MLPs on vector observations."""
    if is_atari(cfg.env):
        return RNDReward(*rnd_cnn(), obs_shape=(1, 84, 84), in_key=("next", "pixels"), last_frame=True,
                         gamma=cfg.gamma_int, reward_norm=cfg.int_reward_norm)
    probe = check_env_id(cfg.env, **env_kwargs(cfg))
    obs_dim = int(probe.observation_space.shape[0])
    probe.close()
    return RNDReward(*rnd_mlp(obs_dim), obs_shape=(obs_dim,), gamma=cfg.gamma_int, reward_norm=cfg.int_reward_norm)


def make_loss(cfg: Config, actor, critic) -> RNDPPOLoss:
    return RNDPPOLoss(actor, critic, make_rnd(cfg), clip_epsilon=cfg.clip_epsilon, entropy_coef=cfg.entropy_coef,
                      value_coef=cfg.value_coef)


def add_intrinsic_reward(cfg: Config, data, loss: RNDPPOLoss) -> None:
    """r_int for every step of the batch (the first batch also starts the observation statistics)."""
    if loss.rnd.obs_stats.count < 1:
        loss.rnd.update_obs_stats(data[loss.rnd.in_keys[0]])
    loss.rnd(data)


def estimate(cfg: Config, data, loss: RNDPPOLoss) -> None:
    """A_t = c_ext A_ext + c_int A_int and the targets G_ext, G_int, with the current value heads."""
    estimate_two_streams(data, loss.critic, gamma_ext=cfg.gamma, gamma_int=cfg.gamma_int, lmbda=cfg.gae_lambda,
                         c_ext=cfg.c_ext, c_int=cfg.c_int)


# drawn in training_curves.png (and logged, as every loss): what curiosity does over the run
CURVES = ("train/intrinsic_reward", "train/intrinsic_return", "train/loss_rnd", "train/loss_value_int",
          "train/loss_value_ext", "train/entropy")


def update(cfg: Config, data, loss: RNDPPOLoss, optim, frames: int, *, check=None, shard=None) -> dict:
    """The learner's update on a batch from Ray actors: r_int, ε for ``frames``, then PPO's epochs on A_t."""
    add_intrinsic_reward(cfg, data, loss)
    ppo.set_clip(cfg, loss, frames)
    return update_on_batch(cfg, data, loss, optim, estimate=estimate, check=check, shard=shard)


def make_actor_env(cfg: Config, index: int):
    """A Ray actor's envs (Atari with the book's RND episode rules)."""
    return distributed_ppo.make_actor_env(cfg, index, **(MONTEZUMA_RULES if is_atari(cfg.env) else {}))


def train(cfg: Config, **components) -> dict:
    """Trains and returns the summary; any component of on_policy.train may be swapped. With --num-actors N,
    chapter 12's Ray actors collect and this process learns (distributed_ppo.train with this recipe's parts)."""
    if cfg.num_actors:
        parts = dict(make_loss=make_loss, update=update, make_actor_env=make_actor_env, make_networks=make_networks,
                     make_env=make_env) | components
        return distributed_ppo.train(cfg, recipe="ppo_rnd", curves=CURVES, **parts)
    parts = dict(make_loss=make_loss, estimate=estimate, before_update=ppo.set_clip, prepare=add_intrinsic_reward,
                 make_networks=make_networks, make_env=make_env) | components
    return train_on_policy(cfg, recipe="ppo_rnd", curves=CURVES, **parts)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
