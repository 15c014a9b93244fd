"""Chapter 7.3: policy evaluation with a neural network: V(s; θ) fitted by regression to Monte Carlo returns G_t.

    python -m recipes.nn_policy_evaluation                      # service dog, uniform random π, γ 0.9
    python -m recipes.nn_policy_evaluation --env CartPole-v1    # a gymnasium env under its random policy

Algorithm:
    generate episodes with π; for every step t (every visit): G_t = R_{t+1} + γ G_{t+1}      (discounted_returns)
    D ← {(S_t, G_t)}                                                              (a replay buffer)
    repeat: sample a minibatch from D; θ ← θ − lr ∇_θ mean (G_t − V(S_t; θ))²      (Adam)

V(s; θ) is an MLP (TorchRL ValueOperator) on one-hot(s) for a finite MDP, on the observation for a gymnasium
env. The episodes are one per env of a batched TorchRL env, from env.rollout under the uniform random policy
(the action mask keeps it to legal actions). A 500-step CartPole truncation counts as the end of the episode.
The learning rate decays linearly to 0: G_t is noisy (std ≈ 6 on the service dog), and at a constant rate the
minibatch noise keeps V jittering around the mean return.

Expected: the service dog's V(s; θ) lands on the exact V_π = -2.66, -1.85, 3.17, -3.33 (room1, room2, room3,
outside) to within the Monte Carlo noise of the sample (the "MC mean" column, the average of the G_t of each
state: with one-hot inputs it is the least-squares optimum).
A gymnasium env has no exact V_π; the recipe reports the mean squared error on the returns of held-out
episodes beside their variance (R² = 1 − MSE/var: how much of the spread of G_t the state explains).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import ActionMask, TransformedEnv
from torchrl.modules import MLP, ValueOperator

from envs.book_mdps import BOOK_MDPS
from envs.gym_envs import check_env_id, make_gym_env, obs_dim
from modules.returns import discounted_returns
from modules.tabular import dp
from recipes.common.config import RunConfig, check_int, check_positive, check_unit, main
from envs.errors import ConfigError, TrainingError
from recipes.common.plots import line_plot
from recipes.common.report import format_table
from recipes.common.run import Run
from recipes.common.seeding import seed_everything


@dataclass
class Config(RunConfig):
    env: str = "service-dog"
    """a finite MDP (service-dog, student, casino, max-bias: exact V_π known) or a gymnasium id (CartPole-v1, ...)"""
    gamma: float = 0.9
    """discount factor γ"""
    num_episodes: int | None = None
    """episodes of the random policy, run side by side, one per env (default: 10000 on a finite MDP, 1000 on a
    gymnasium env, whose steps cost far more)"""
    max_episode_steps: int = 300
    """rollout length; an episode still running then is dropped (its returns are unknown)"""
    holdout: float = 0.2
    """fraction of the episodes held out to measure the fit (gymnasium envs)"""
    hidden: tuple[int, ...] = (64, 64)
    """hidden layer sizes of V(s; θ)"""
    lr: float = 1e-3
    """Adam learning rate at the start (it decays linearly to 0)"""
    batch_size: int = 128
    """(s, G) pairs per gradient step"""
    num_updates: int = 3000
    """gradient steps"""

    def validate(self) -> None:
        super().validate()
        check_unit(self, "gamma")
        check_positive(self, "lr")
        if self.num_episodes is not None:
            check_int(self, "num_episodes")
        for name in ("max_episode_steps", "hidden", "batch_size", "num_updates"):
            check_int(self, name)
        if not 0.0 < self.holdout < 1.0:
            raise ConfigError("holdout", self.holdout, "must be in (0, 1)")


def episodes_of(cfg: Config) -> int:
    return cfg.num_episodes or (10_000 if cfg.env in BOOK_MDPS else 1_000)


def build(cfg: Config):
    """(TorchRL env, finite MDP or None, featurise obs → input of V, input size)."""
    if cfg.env in BOOK_MDPS:
        mdp = BOOK_MDPS[cfg.env]()
        env = TransformedEnv(mdp.to_env(batch_size=episodes_of(cfg), seed=cfg.seed), ActionMask())
        return env, mdp, lambda s: F.one_hot(s, mdp.num_states).float(), mdp.num_states
    check_env_id(cfg.env)  # a ConfigError for unknown ids
    env = make_gym_env(cfg.env, num_envs=episodes_of(cfg), seed=cfg.seed)
    k = env.observation_spec["observation"].ndim - env.batch_dims  # dimensions of one observation
    return env, None, lambda obs: obs.float().flatten(-k), obs_dim(env)


@torch.no_grad()
def first_episode_returns(env, cfg: Config) -> TensorDict:
    """(S_t, G_t) for every step of each env's first episode, [num_episodes, T], with a mask of those steps.

    Only the first episode counts: keeping every episode that happens to finish within the rollout would
    favour short episodes (a long one is more likely to be cut), which biases the returns.
    """
    data = env.rollout(cfg.max_episode_steps, break_when_any_done=False)  # no policy: uniform random legal actions
    done = data["next", "done"].squeeze(-1)  # [N, T]; finished envs restart by themselves
    G = discounted_returns(data["next", "reward"].float().squeeze(-1), cfg.gamma, done=done)  # [N, T]
    first = (done.cumsum(-1) - done.long() == 0) & done.any(-1, keepdim=True)  # steps of a finished first episode
    return TensorDict(observation=data["observation"], G=G, first=first, batch_size=data.shape)


def make_value_net(cfg: Config, featurise, in_features: int) -> TensorDictSequential:
    """V(s; θ): features of the observation → MLP → "state_value"."""
    features = TensorDictModule(featurise, in_keys=["observation"], out_keys=["features"])
    mlp = MLP(in_features=in_features, out_features=1, num_cells=list(cfg.hidden), activation_class=nn.ReLU)
    return TensorDictSequential(features, ValueOperator(mlp, in_keys=["features"]))


def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    env, mdp, featurise, in_features = build(cfg)
    n = episodes_of(cfg)
    with Run("nn_policy_evaluation", cfg, env=cfg.env) as run, run.progress(cfg.num_updates, "updates") as bar:
        pairs = first_episode_returns(env, cfg)
        finished = int(pairs["first"].any(-1).sum())
        if mdp is None:  # hold out whole episodes: their returns test the fit
            n_test = max(1, round(cfg.holdout * n))
            train_pairs, test_pairs = pairs[:-n_test], pairs[-n_test:]
            test_pairs = test_pairs[test_pairs["first"]]
        else:
            train_pairs, test_pairs = pairs, None
        train_pairs = train_pairs[train_pairs["first"]]  # flat [n] pairs (S_t, G_t)
        if train_pairs.numel() < cfg.batch_size:
            raise ConfigError("num_episodes", n, f"gave {train_pairs.numel()} (S_t, G_t) pairs, fewer "
                              f"than --batch-size {cfg.batch_size}")
        run.print(f"{train_pairs.numel()} (S_t, G_t) pairs for training, from {finished} finished episodes "
                  f"(of {n}) of the random policy on {cfg.env}, γ = {cfg.gamma}")

        value_net = make_value_net(cfg, featurise, in_features)
        optim = torch.optim.Adam(value_net.parameters(), lr=cfg.lr)
        schedule = torch.optim.lr_scheduler.LambdaLR(optim, lambda k: 1.0 - k / cfg.num_updates)  # lr → 0
        buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(train_pairs.numel()), batch_size=cfg.batch_size)
        buffer.extend(train_pairs.select("observation", "G"))  # D = {(S_t, G_t)}
        losses = []
        for k in range(1, cfg.num_updates + 1):
            # ---- the update: θ ← θ − lr ∇_θ mean_b (G_b − V(S_b; θ))² ---------------------------------
            batch = value_net(buffer.sample())
            loss = F.mse_loss(batch["state_value"].squeeze(-1), batch["G"])
            if not torch.isfinite(loss):
                raise TrainingError(f"loss is {loss.item()} at update {k}; try a smaller --lr")
            optim.zero_grad()
            loss.backward()
            optim.step()
            schedule.step()
            losses.append(loss.item())
            if k % 100 == 0:
                run.log({"train/loss": sum(losses[-100:]) / 100}, step=k)
            bar.update(1)
        curve = [sum(losses[i:i + 100]) / len(losses[i:i + 100]) for i in range(0, len(losses), 100)]
        line_plot(run.dir / "loss.png", list(range(100, 100 * len(curve) + 1, 100)),
                  {"mean (G − V)² of 100 steps": curve},
                  xlabel="updates", ylabel="loss", title=f"V(s; θ) on {cfg.env}")
        results = report_finite(run, cfg, mdp, value_net, train_pairs) if mdp is not None else \
            report_heldout(run, value_net, train_pairs, test_pairs)
        return run.finish(pairs=train_pairs.numel(), episodes=finished, final_loss=curve[-1], **results)


@torch.no_grad()
def report_finite(run, cfg: Config, mdp, value_net, pairs) -> dict:
    """V(s; θ) per state beside the sample mean of G_t and the exact V_π (dynamic programming)."""
    exact = dp.policy_evaluation(mdp, mdp.random_policy(), cfg.gamma, theta=1e-10)[0]
    states = [s for s in range(mdp.num_states) if not mdp.terminal[s]]
    V = value_net(TensorDict(observation=torch.tensor(states), batch_size=[len(states)]))["state_value"].squeeze(-1)
    obs, G = pairs["observation"], pairs["G"]
    mc_mean = [float(G[obs == s].mean()) if (obs == s).any() else float("nan") for s in states]
    rows = [["V(s; θ)", *V.tolist()], ["MC mean", *mc_mean], ["exact V_π", *exact[states].tolist()]]
    run.print(format_table(["", *(mdp.state_names[s] for s in states)], rows))
    names = [mdp.state_names[s] for s in states]
    return {"values": dict(zip(names, V.tolist())), "mc_mean": dict(zip(names, mc_mean)),
            "exact": dict(zip(names, exact[states].tolist())),
            "max_abs_error": float((V.double() - exact[states]).abs().max())}


@torch.no_grad()
def report_heldout(run, value_net, train_pairs, test_pairs) -> dict:
    """Mean squared error of V(S_t; θ) against the held-out G_t, beside their variance (predicting the mean)."""
    def mse(p):
        return float(F.mse_loss(value_net(p.select("observation"))["state_value"].squeeze(-1), p["G"]))

    var = float(test_pairs["G"].var(unbiased=False))
    out = {"train_mse": mse(train_pairs), "heldout_mse": mse(test_pairs), "heldout_var": var,
           "heldout_pairs": test_pairs.numel()}
    out["heldout_r2"] = 1.0 - out["heldout_mse"] / var if var > 0 else float("nan")
    run.print(format_table(["", "train MSE", "held-out MSE", "held-out var(G)", "held-out R²"],
                           [["", out["train_mse"], out["heldout_mse"], var, out["heldout_r2"]]], digits=3))
    return out


if __name__ == "__main__":
    main(Config, train, description=__doc__)
