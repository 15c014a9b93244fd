"""Chapter 2: the discounted return G_t = R_{t+1} + γ R_{t+2} + γ² R_{t+3} + … = R_{t+1} + γ G_{t+1}."""

from __future__ import annotations

import torch


def discounted_returns(rewards, gamma: float, mask: torch.Tensor | None = None) -> torch.Tensor:
    """G_t for every step of (a batch of) episodes, computed backwards.

    ``rewards[..., t]`` is R_{t+1}; ``mask`` (same shape, bool) marks real steps: returns are 0 on padding
    and the sum stops at the episode's end. ``discounted_returns([-1, -1, -1, 10], 0.9)[0] == 4.58``.
    """
    r = torch.as_tensor(rewards, dtype=torch.float64)
    if mask is not None:
        r = torch.where(mask, r, 0.0)
    G = torch.zeros_like(r)
    G_next = torch.zeros(r.shape[:-1], dtype=r.dtype)
    for t in reversed(range(r.shape[-1])):
        G_next = r[..., t] + gamma * G_next  # G_t = R_{t+1} + γ G_{t+1}
        G[..., t] = G_next
    return G
