"""What TorchRL lacks for the book's policy-gradient recipes: Monte Carlo returns over complete episodes, the
γ^t weights of REINFORCE, a critic-free policy-gradient loss, and whole-episode batches.

    G = mc_returns(reward, done, γ)                  # G_t = Σ_k γ^k r_{t+k+1}, reset at episode ends
    w = gamma_t(done, γ)                             # γ^t, t = step index inside its episode
    loss = PolicyGradientLoss(actor)(td)             # −mean(log π(a_t|s_t) · advantage_t) − c_H · H(π)

TorchRL's ReinforceLoss and A2CLoss both demand a critic, so plain REINFORCE (book 9.3) uses PolicyGradientLoss.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.objectives.value.functional import reward2go


def mc_returns(reward: torch.Tensor, done: torch.Tensor, gamma: float) -> torch.Tensor:
    """G_t = r_{t+1} + γ G_{t+1} along dim 0 (time), with G = 0 after a step whose ``done`` is set.
    ``reward``/``done``: [T, 1]; every episode must end inside the sequence (no bootstrapping)."""
    return reward2go(reward, done, gamma=gamma, time_dim=-2)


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


class EpisodeBatcher:
    """Turns fixed-length collector batches [N, T] into batches of complete episodes, for Monte Carlo returns.

    Each env's unfinished episode waits for the next batch; ``add`` returns the episodes that ended (flattened to
    [M], each one ending at a done step) or None. An episode that straddles two batches was acted by two
    consecutive policies θ_k, θ_k+1 (the book updates after every episode, so its episodes use one θ).
    ``clear`` forgets unfinished episodes (the trainer calls it when the envs start new episodes)."""

    def __init__(self):
        self.pending: list[TensorDictBase | None] = []

    def clear(self) -> None:
        self.pending = []

    def add(self, data: TensorDictBase) -> TensorDictBase | None:
        if not self.pending:
            self.pending = [None] * data.shape[0]
        complete = []
        for i in range(data.shape[0]):
            seg = data[i] if self.pending[i] is None else torch.cat([self.pending[i], data[i]], 0)
            ends = seg["next", "done"].reshape(-1).nonzero()
            if ends.numel() == 0:
                self.pending[i] = seg
                continue
            cut = int(ends[-1]) + 1
            complete.append(seg[:cut])
            self.pending[i] = seg[cut:] if cut < seg.shape[0] else None
        return torch.cat(complete, 0) if complete else None


class ReturnScaler(nn.Module):
    """r_t / std(G) with G the running discounted return of each env (G ← γ G + r_t, reset at episode ends),
    as gymnasium's NormalizeReward: rewards keep their sign and mean, returns get a unit scale (MuJoCo PPO)."""

    def __init__(self, gamma: float):
        super().__init__()
        self.gamma = gamma
        self.g = torch.zeros(0)  # not checkpointed: episodes restart right after every checkpoint
        self.register_buffer("mean", torch.zeros((), dtype=torch.float64))
        self.register_buffer("var", torch.ones((), dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    def clear(self) -> None:
        """New episodes in every env: the running returns restart at 0."""
        self.g = torch.zeros(0)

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
        x = torch.stack(returns).to(torch.float64).reshape(-1)
        n, total = x.numel(), self.count + x.numel()
        delta = x.mean() - self.mean
        self.var.copy_((self.var * self.count + x.var(unbiased=False) * n + delta ** 2 * self.count * n / total) / total)
        self.mean += delta * n / total
        self.count.copy_(total)
        return reward / torch.sqrt(self.var + 1e-8).to(reward.dtype)
