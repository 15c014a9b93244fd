"""The discounted return G_t = R_{t+1} + γ R_{t+2} + γ² R_{t+3} + … = R_{t+1} + γ G_{t+1} (book ch 2), the one
function every Monte Carlo method here uses: tabular MC (padded episodes batched over runs), linear MC control,
neural policy evaluation and REINFORCE (episodes back to back, cut by done flags).

    discounted_returns([-1, -1, -1, 10], 0.9)[0]                 # 4.58, float64
    discounted_returns(ep.rewards, γ, ep.mask)                    # [runs, T], 0 on the padding after each episode
    discounted_returns(reward, γ, done=done, time_dim=-2)         # [T, 1] collector steps, G restarts after a done
"""

from __future__ import annotations

import torch


def discounted_returns(rewards, gamma: float, mask: torch.Tensor | None = None, *, done: torch.Tensor | None = None,
                       time_dim: int = -1) -> torch.Tensor:
    """G_t for every step, computed backwards along ``time_dim``; every other dim is a batch dim.

    ``rewards[..., t]`` is R_{t+1}. ``done`` (bool, same shape): step t ends an episode, so
    G_t = R_{t+1} + γ (1 − done_t) G_{t+1}; sequences must end at an episode's end (no bootstrapping).
    ``mask`` (bool, same shape) marks real steps of padded episodes: rewards are 0 on padding, so returns are 0
    there and the sum stops at the episode's end. A floating tensor keeps its dtype; anything else (lists,
    integer tensors) gives float64. ``discounted_returns([-1, -1, -1, 10], 0.9)[0] == 4.58``.
    """
    r = torch.as_tensor(rewards)
    if not (isinstance(rewards, torch.Tensor) and r.is_floating_point()):
        r = r.to(torch.float64)
    if mask is not None:
        r = torch.where(mask, r, 0.0)
    r = r.movedim(time_dim, -1)
    keep = None if done is None else ~done.movedim(time_dim, -1)
    G = torch.zeros_like(r)
    G_next = torch.zeros(r.shape[:-1], dtype=r.dtype)
    for t in reversed(range(r.shape[-1])):
        if keep is not None:
            G_next = G_next * keep[..., t]  # G_{t+1} = 0 after an episode's last step
        G_next = r[..., t] + gamma * G_next  # G_t = R_{t+1} + γ G_{t+1}
        G[..., t] = G_next
    return G.movedim(-1, time_dim)
