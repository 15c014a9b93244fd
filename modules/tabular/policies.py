"""Greedy and ε-greedy action selection over legal actions, batched over B runs (ε schedules: modules/exploration.py).

Ties between maximal actions are broken uniformly at random, as the book's ``argmax_over_legal_actions``.
"""

from __future__ import annotations

import torch

NEG_INF = float("-inf")


def v_from_q(Q: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
    """V(s) = max over legal a of Q(s, a) (0 where no action is legal, i.e. terminal states)."""
    return torch.where(legal.any(-1), torch.where(legal, Q, NEG_INF).max(-1).values, 0.0)


def greedy(Q: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
    """argmax over legal a of Q(s, a), first index on ties (deterministic; for reports); -1 if none legal."""
    return torch.where(legal.any(-1), torch.where(legal, Q, NEG_INF).argmax(-1), -1)


def _pick(mask: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
    """A uniformly random True index per row of ``mask`` [B, A]."""
    u = 1.0 - torch.rand(mask.shape, generator=generator)  # in (0, 1], so a True entry always wins
    return (u * mask).argmax(-1)


def epsilon_greedy(q: torch.Tensor, legal: torch.Tensor, epsilon, generator: torch.Generator | None = None):
    """With probability ε a random legal action, otherwise a greedy one (random among ties). q: [B, A]."""
    best = (q == torch.where(legal, q, NEG_INF).max(-1, keepdim=True).values) & legal
    explore = torch.rand(q.shape[:-1], generator=generator) < torch.as_tensor(epsilon)
    return _pick(torch.where(explore.unsqueeze(-1), legal, best), generator)


def greedy_random_ties(q: torch.Tensor, legal: torch.Tensor, generator: torch.Generator | None = None):
    """argmax over legal actions, ties broken at random; q: [B, A]."""
    return epsilon_greedy(q, legal, 0.0, generator)


def epsilon_soft(Q: torch.Tensor, legal: torch.Tensor, epsilon, generator: torch.Generator | None = None):
    """The ε-soft policy of MC control: ε/|A(s)| on each legal action, plus 1 − ε on a greedy one. [..., S, A]."""
    shape = Q.shape
    flat_q, flat_legal = Q.reshape(-1, shape[-1]), legal.expand(shape).reshape(-1, shape[-1])
    a_star = greedy_random_ties(flat_q, flat_legal, generator).reshape(shape[:-1])
    n_legal = legal.sum(-1, keepdim=True).clamp(min=1)
    eps = torch.as_tensor(epsilon, dtype=torch.float64).reshape(-1, *[1] * (len(shape) - 1))
    pi = torch.where(legal, eps / n_legal, 0.0).expand(shape).clone()
    pi.scatter_add_(-1, a_star.unsqueeze(-1), (1.0 - eps).expand(*shape[:-1], 1).clone())
    return torch.where(legal.any(-1, keepdim=True), pi, 0.0)


def sample_action(pi: torch.Tensor, s: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """A ~ π(·|S) for each run: pi is [S, A] (one policy) or [B, S, A] (one per run), s is [B]."""
    probs = pi[s] if pi.dim() == 2 else pi[torch.arange(s.shape[0]), s]
    cdf = probs.cumsum(-1)
    # u·total < total = cdf[-1], so the search lands on an action of non-zero probability, whatever the round-off
    u = torch.rand(s.shape, generator=generator, dtype=cdf.dtype).unsqueeze(-1) * cdf[..., -1:]
    return torch.searchsorted(cdf, u, right=True).squeeze(-1)
