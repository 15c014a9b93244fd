"""Running mean and variance of everything seen so far, merged one batch at a time: the statistics behind
observation normalisation (envs/obs_norm.py), reward scaling (modules/pg_losses.py: ReturnScaler) and RND.

    stats = RunningMeanStd((obs_dim,))      # or RunningMeanStd() for scalars
    stats.update(batch)                     # batch [..., obs_dim]: every leading dim holds samples
    z = (x - stats.mean) / torch.sqrt(stats.var + 1e-8)

Merging a batch of n samples (mean m_B, variance v_B) into the statistics of N earlier ones (m, v) is the parallel
formula of Chan et al.: δ = m_B − m, m ← m + δ n / (N + n), v ← (v N + v_B n + δ² N n / (N + n)) / (N + n).
The count starts at 1e-4 with m = 0, v = 1 (as gymnasium's RunningMeanStd), so the first merge needs no special
case and gives the batch's own statistics to within 1e-4 / n. Everything is float64.
"""

from __future__ import annotations

import torch
from torch import nn


class RunningMeanStd(nn.Module):
    """Buffers ``mean`` and ``var`` (``shape``) and ``count`` (a scalar), float64, in the state_dict."""

    def __init__(self, shape: tuple[int, ...] | torch.Size = ()):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merges the samples of ``x`` [..., *shape] (all leading dims are sample dims; an empty batch is a no-op)."""
        x = x.reshape(-1, *self.mean.shape).to(self.mean.device, torch.float64)
        if x.shape[0] == 0:
            return
        self.merge(x.shape[0], x.mean(0), x.var(0, unbiased=False))

    @torch.no_grad()
    def merge(self, n, mean: torch.Tensor, var: torch.Tensor) -> None:
        """Merges the statistics of n samples (their mean and variance), e.g. another RunningMeanStd's: what
        distributed actors send the learner (recipes/distributed_ppo.py)."""
        n = torch.as_tensor(n, dtype=torch.float64, device=self.mean.device)
        mean, var = mean.to(self.mean.device, torch.float64), var.to(self.mean.device, torch.float64)
        total = self.count + n
        delta = mean - self.mean
        m2 = self.var * self.count + var * n + delta.pow(2) * self.count * n / total
        self.mean += delta * n / total
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def merge_from(self, other: "RunningMeanStd") -> None:
        """Merges another RunningMeanStd (its count includes the 1e-4 prior, negligible next to real counts)."""
        self.merge(other.count, other.mean, other.var)
