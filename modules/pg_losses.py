"""What TorchRL lacks for the book's policy-gradient recipes: the γ^t weights of REINFORCE, a critic-free
policy-gradient loss, reward scaling by the running std of the return, and PPO's clipped loss with less work
per call.

    w = gamma_t(done, γ)                             # γ^t, t = step index inside its episode
    loss = PolicyGradientLoss(actor)(td)             # −mean(log π(a_t|s_t) · advantage_t) − c_H · H(π)
    reward = ReturnScaler(γ)(reward, done)           # r_t / std(running discounted return)
    loss = LeanClipPPOLoss(actor, critic, ...)       # TorchRL's ClipPPOLoss, the same losses and gradients

Monte Carlo returns G_t are modules/returns.py's ``discounted_returns``; whole-episode batches are
modules/episodes.py's ``EpisodeBatcher``. TorchRL's ReinforceLoss and A2CLoss both demand a critic, so plain
REINFORCE (book 9.3) uses PolicyGradientLoss.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.objectives import ClipPPOLoss

from envs.running_stats import RunningMeanStd
from modules.returns import discounted_returns


def gamma_t(done: torch.Tensor, gamma: float) -> torch.Tensor:
    """γ^t for each step of [T, 1] ``done`` flags, t counted from the start of the step's episode."""
    done = done.reshape(-1)
    idx = torch.arange(done.numel())
    starts = torch.zeros_like(done)
    starts[0] = True
    starts[1:] = done[:-1]
    t = idx - torch.cummax(torch.where(starts, idx, torch.zeros_like(idx)), 0).values
    return torch.pow(gamma, t.to(torch.float32)).unsqueeze(-1)


class PolicyGradientLoss(nn.Module):
    """−mean_t(log π_θ(a_t|s_t) · A_t) − c_H · mean_t H(π_θ(·|s_t)), with A_t read from ``advantage``.

    For REINFORCE A_t = γ^t G_t (book 9.3). Outputs ``loss_objective``, ``loss_entropy`` and ``entropy``."""

    def __init__(self, actor, entropy_coef: float = 0.0):
        super().__init__()
        self.actor = actor
        self.entropy_coef = entropy_coef

    def forward(self, td: TensorDictBase) -> TensorDict:
        dist = self.actor.get_dist(td)
        log_prob = dist.log_prob(td["action"])  # [B]
        advantage = td["advantage"].reshape(log_prob.shape).detach()
        entropy = dist.entropy().mean()
        out = TensorDict(loss_objective=-(log_prob * advantage).mean(), entropy=entropy.detach())
        if self.entropy_coef:
            out["loss_entropy"] = -self.entropy_coef * entropy  # a bonus: higher entropy lowers the loss
        return out


class ReturnScaler(nn.Module):
    """r_t / std(G) with G the running discounted return of each env (G ← γ G + r_t, reset at episode ends),
    as gymnasium's NormalizeReward: rewards keep their sign and mean, returns get a unit scale (MuJoCo PPO).

    The state_dict holds the statistics of G (``stats.*``) and each env's running G (``_extra_state``), so a
    run resumed mid-episode scales as the uninterrupted one."""

    def __init__(self, gamma: float):
        super().__init__()
        self.gamma = gamma
        self.g = torch.zeros(0)  # each env's running return, [num_envs] once the first batch is seen
        self.stats = RunningMeanStd()

    def clear(self) -> None:
        """New episodes in every env: the running returns restart at 0."""
        self.g = torch.zeros(0)

    def get_extra_state(self) -> dict:
        return {"g": self.g.clone()}

    def set_extra_state(self, state: dict) -> None:
        self.g = state["g"].clone()

    @torch.no_grad()
    def forward(self, reward: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        """``reward``, ``done``: [N, T, 1] (env, time); returns the scaled rewards."""
        if self.g.shape != reward.shape[:1]:
            self.g = torch.zeros(reward.shape[0])
        returns = []
        for t in range(reward.shape[1]):
            self.g = self.gamma * self.g + reward[:, t, 0]
            returns.append(self.g.clone())
            self.g = self.g * (~done[:, t, 0])
        self.stats.update(torch.stack(returns))
        return reward / torch.sqrt(self.stats.var + 1e-8).to(reward.dtype)


class LeanClipPPOLoss(ClipPPOLoss):
    """TorchRL's ClipPPOLoss (the same constructor, value estimator, keys and clip-ε buffer) whose forward
    computes only what the update needs:

        ρ_t = π_θ(a_t|s_t) / π_θ_old(a_t|s_t)
        loss_objective = −mean min(ρ_t A_t, clip(ρ_t, 1 − ε, 1 + ε) A_t)
        loss_entropy = −c_H mean H(π_θ(·|s_t)),   loss_critic = c_V mean (V_w(s_t) − target)²  (or Huber)

    and logs clip_fraction, kl_approx, entropy and explained_variance. What it leaves out, per minibatch: the
    batch clone, the ESS and max/mean ratio diagnostics and the functional parameter swap (it is built with
    functional=False: the actor's and critic's own parameters are the loss's). On CartPole's 64-frame minibatches
    that is ~30% of a whole gradient step (benchmarks/ppo_speed.py, README). tests/unit/test_pg_parts.py checks
    that both give the same losses and gradients on the same batch, clipped and not."""

    def __init__(self, actor, critic, **kwargs):
        for option in ("normalize_advantage", "clip_value", "functional"):
            if kwargs.get(option):
                raise ValueError(f"LeanClipPPOLoss does not take {option}=True (use ClipPPOLoss)")
        kwargs.pop("functional", None)
        super().__init__(actor, critic, functional=False, **kwargs)

    def forward(self, td: TensorDictBase) -> TensorDict:
        td = td.copy()  # the critic writes V_w(s_t) into it: not into the caller's batch
        advantage = td.get(self.tensor_keys.advantage)
        log_weight, dist, kl_approx, _ = self._log_weight(td, adv_shape=advantage.shape[:-1])  # log ρ_t
        clipped = log_weight.clamp(*self._clip_bounds)  # log clip(ρ_t, 1 − ε, 1 + ε)
        gain = torch.minimum(log_weight.exp() * advantage, clipped.exp() * advantage)
        out = {"loss_objective": -gain.mean(), "kl_approx": kl_approx.detach().mean(),
               "clip_fraction": (clipped != log_weight).float().mean().detach()}
        if self.entropy_bonus:
            entropy = self._get_entropy(dist, adv_shape=advantage.shape[:-1])
            out["entropy"] = entropy.detach().mean()
            out["loss_entropy"] = self._weighted_loss_entropy(entropy).mean()
        if self._has_critic:
            loss_critic, _, explained_variance = self.loss_critic(td)
            out["loss_critic"] = loss_critic.mean()
            if explained_variance is not None:
                out["explained_variance"] = explained_variance
        return TensorDict(out)
