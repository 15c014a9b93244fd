"""Chapter 4: Monte Carlo evaluation and control, batched over B independent runs.

Episodes come from ``env.episodes(act, n, max_steps, generator)`` (a FiniteMDP or model-free
GymEpisodes) as padded tensors; returns G_t are computed backwards for all of them at once.
"""

from __future__ import annotations

import torch

from modules.returns import discounted_returns
from modules.tabular.policies import epsilon_soft, sample_action


def first_visit_mask(keys: torch.Tensor, mask: torch.Tensor, num_keys: int) -> torch.Tensor:
    """True at step t if ``keys[n, t]`` (a state, or a state-action index) did not occur earlier in episode n."""
    n, T = keys.shape
    t = torch.arange(T).expand(n, T)
    first = torch.full((n, num_keys), T, dtype=torch.int64)
    first.scatter_reduce_(1, keys, torch.where(mask, t, T), reduce="amin")
    return mask & (first.gather(1, keys) == t)


def _accumulate(sums: torch.Tensor, counts: torch.Tensor, run: torch.Tensor, keys: torch.Tensor,
                G: torch.Tensor, use: torch.Tensor) -> None:
    """sums[run, key] += G and counts[run, key] += 1 for every step marked in ``use``."""
    K = sums.shape[1]
    flat = (run * K + keys)[use]
    sums.view(-1).index_add_(0, flat, G[use])
    counts.view(-1).index_add_(0, flat, torch.ones_like(G[use]))


def _incremental_mean(mean: torch.Tensor, counts: torch.Tensor, run: torch.Tensor, keys: torch.Tensor,
                      G: torch.Tensor, use: torch.Tensor) -> None:
    """mean ← mean + (G − mean) / N for every marked visit, in place; over a batch it is the running mean."""
    batch_sum, batch_n = torch.zeros_like(mean), torch.zeros_like(mean)
    _accumulate(batch_sum, batch_n, run, keys, G, use)
    counts += batch_n
    mean += torch.where(counts > 0, (batch_sum - batch_n * mean) / counts.clamp(min=1), 0.0)


def mc_evaluation(env, pi: torch.Tensor, gamma: float, num_episodes: list[int], num_runs: int, *,
                  method: str = "first-visit", q: bool = False, episodes_per_batch: int = 1,
                  max_steps: int = 1000, generator: torch.Generator | None = None, progress=None) -> dict:
    """MC prediction of V_π (or Q_π with ``q=True``) for each budget in ``num_episodes``.

    ``method``: ``first-visit`` or ``every-visit`` average the returns that follow the (first) visits;
    ``incremental`` keeps a running mean V ← V + (G − V)/N over every visit (same estimate, no sums).
    Runs see budgets as prefixes of one stream of episodes. Returns {budget: (table, visits N)}, each
    [B, S] or [B, S, A].
    """
    S, A = env.num_states, env.num_actions
    K = S * A if q else S
    sums = torch.zeros(num_runs, K, dtype=torch.float64)
    counts = torch.zeros(num_runs, K, dtype=torch.float64)
    V = torch.zeros(num_runs, K, dtype=torch.float64)  # the running mean of the incremental method
    out, done = {}, 0
    for budget in sorted(num_episodes):
        while done < budget:
            k = min(episodes_per_batch, budget - done)  # k episodes per run in this batch
            ep = env.episodes(lambda s: sample_action(pi, s, generator), num_runs * k, max_steps, generator)
            run = torch.arange(num_runs).repeat(k).unsqueeze(-1).expand_as(ep.states)
            keys = ep.states * A + ep.actions if q else ep.states
            G = discounted_returns(ep.rewards, gamma, ep.mask)  # G_t for every step
            use = first_visit_mask(keys, ep.mask, K) if method == "first-visit" else ep.mask
            if method == "incremental":
                _incremental_mean(V, counts, run, keys, G, use)  # V(S_t) ← V(S_t) + (G_t − V(S_t)) / N(S_t)
            else:
                _accumulate(sums, counts, run, keys, G, use)  # V(s) = (sum of G after visits) / N(s)
            done += k
            if progress is not None:
                progress.update(k)
        table = V.clone() if method == "incremental" else sums / counts.clamp(min=1)
        shape = (num_runs, S, A) if q else (num_runs, S)
        out[budget] = (table.view(shape), counts.view(shape).clone())
    return out


def mc_control(env, gamma: float, num_episodes: list[int], num_runs: int, *, epsilon: float = 1.0,
               first_visit: bool = True, max_steps: int = 1000, generator: torch.Generator | None = None,
               progress=None) -> dict:
    """On-policy first-visit MC control with ε-soft policies and GLIE ε = 1/i (book algorithm 4.x).

    Starts from the uniform random policy. After episode i: Q(S,A) ← Q(S,A) + (G − Q(S,A)) / N(S,A) for
    the (first) visits, then the visited states' policy becomes ε-soft greedy in Q with the current ε,
    and ε ← 1/i. Returns {budget: (Q [B, S, A], visits N [B, S, A])}.
    """
    S, A = env.num_states, env.num_actions
    legal = env.legal
    rows = torch.arange(num_runs)
    pi = env.random_policy().expand(num_runs, S, A).clone()  # π[b, s, a], one policy per run
    Q = torch.zeros(num_runs, S * A, dtype=torch.float64)
    N = torch.zeros(num_runs, S * A, dtype=torch.float64)
    out = {}
    for i in range(1, max(num_episodes) + 1):
        # 1. generate an episode with π (one per run)
        ep = env.episodes(lambda s: sample_action(pi, s, generator), num_runs, max_steps, generator)
        run = rows.unsqueeze(-1).expand_as(ep.states)
        keys = ep.states * A + ep.actions
        G = discounted_returns(ep.rewards, gamma, ep.mask)
        use = first_visit_mask(keys, ep.mask, S * A) if first_visit else ep.mask
        # 2. policy evaluation: Q(S_t, A_t) ← Q(S_t, A_t) + (G_t − Q(S_t, A_t)) / N(S_t, A_t)
        _incremental_mean(Q, N, run, keys, G, use)
        # 3. policy improvement on the states of the episode: π ← ε-soft greedy(Q)
        visited = torch.zeros(num_runs, S, dtype=torch.bool)
        visited[run[ep.mask], ep.states[ep.mask]] = True
        improved = epsilon_soft(Q.view(num_runs, S, A), legal, epsilon, generator)
        pi = torch.where(visited.unsqueeze(-1), improved, pi)
        epsilon = 1.0 / i  # GLIE
        if progress is not None:
            progress.update(1)
        if i in num_episodes:
            out[i] = (Q.view(num_runs, S, A).clone(), N.view(num_runs, S, A).clone())
    return out
