"""The discounted return G_t = R_{t+1} + γ R_{t+2} + γ² R_{t+3} + … = R_{t+1} + γ G_{t+1} (book ch 2), the one
G_t function of every Monte Carlo method here: tabular MC (padded episodes batched over runs), linear MC control,
neural policy evaluation and REINFORCE (episodes back to back, cut by done flags).

    discounted_returns([-1, -1, -1, 10], 0.9)[0]             # 4.58 (float64)
    discounted_returns(ep.rewards, γ, ep.mask)                # [runs, T]; 0 on the padding after each episode
    discounted_returns(reward, γ, done=done, time_dim=-2)     # collector steps [..., T, 1]; G restarts after a done
"""

from __future__ import annotations

import numpy as np
import torch


def discounted_returns(rewards, gamma: float, mask: torch.Tensor | None = None, *, done: torch.Tensor | None = None,
                       time_dim: int = -1) -> torch.Tensor:
    """G_t for every step, computed backwards along ``time_dim``; every other dim is a batch dim.

    ``rewards[..., t]`` is R_{t+1}. ``done`` (bool, the shape of ``rewards``): step t is an episode's last, so
    G_t = R_{t+1} + γ (1 − done_t) G_{t+1}; what follows the last done is treated as ending with the sequence
    (no bootstrapping). ``mask`` (bool, the same shape) marks the real steps of padded episodes: rewards count
    as 0 on padding, so returns are 0 there and the sum stops at the episode's end. A floating tensor keeps its
    dtype; anything else (a list, an integer tensor) gives float64.
    """
    r = torch.as_tensor(rewards)
    if not (isinstance(rewards, torch.Tensor) and r.is_floating_point()):
        r = r.to(torch.float64)
    if mask is not None:
        r = torch.where(mask, r, 0.0)
    discount = torch.full_like(r, gamma)  # γ, or 0 after an episode's last step
    if done is not None:
        discount = discount.masked_fill(done, 0.0)
    # time first; each step is one vectorised update of every sequence (numpy: far less overhead per step)
    r_t = r.detach().movedim(time_dim, 0).cpu().numpy()
    d_t = discount.detach().movedim(time_dim, 0).cpu().numpy()
    G = np.empty_like(r_t)
    G_next = np.zeros_like(r_t[0]) if len(r_t) else None
    for t in reversed(range(len(r_t))):
        G_next = r_t[t] + d_t[t] * G_next  # G_t = R_{t+1} + γ G_{t+1}
        G[t] = G_next
    return torch.from_numpy(G).to(r.device).movedim(0, time_dim)
