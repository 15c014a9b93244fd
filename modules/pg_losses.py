"""What TorchRL lacks for the book's policy-gradient recipes: the γ^t weights of REINFORCE, a critic-free
policy-gradient loss, and reward scaling by the running std of the return.

    w = gamma_t(done, γ)                             # γ^t, t = step index inside its episode
    loss = PolicyGradientLoss(actor)(td)             # −mean(log π(a_t|s_t) · advantage_t) − c_H · H(π)
    reward = ReturnScaler(γ)(reward, done)           # r_t / std(running discounted return)

Monte Carlo returns G_t are modules/returns.py's ``discounted_returns``; whole-episode batches are
modules/episodes.py's ``EpisodeBatcher``. TorchRL's ReinforceLoss and A2CLoss both demand a critic, so plain
REINFORCE (book 9.3) uses PolicyGradientLoss.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn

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
