"""Chapters 2-3: Bellman equations solved by dynamic programming on a known model (P, R).

Backups are synchronous and vectorised over states: V_{k+1} = f(V_k). Sweeps stop when
max_s |V_{k+1}(s) − V_k(s)| < θ (the book's ``delta_threshold`` 1e-5). Terminal states have no legal
action and P = 0 out of them, so their value stays 0 without special cases.
"""

from __future__ import annotations

import torch

from envs.finite_mdp import FiniteMDP
from modules.tabular.policies import greedy, v_from_q


def q_from_v(mdp: FiniteMDP, V: torch.Tensor, gamma: float) -> torch.Tensor:
    """Q(s, a) = r(s, a) + γ Σ_s' p(s'|s, a) V(s'), shape [S, A]."""
    return mdp.R + gamma * mdp.P @ V


def mrp_values_exact(mdp: FiniteMDP, gamma: float) -> torch.Tensor:
    """The MRP Bellman equation V = R + γ P V solved exactly: V = (I − γ P)⁻¹ R."""
    P, R = mdp.P[:, 0, :], mdp.R[:, 0]
    return torch.linalg.solve(torch.eye(mdp.num_states, dtype=P.dtype) - gamma * P, R)


def mrp_values(mdp: FiniteMDP, gamma: float, theta: float = 1e-5, max_sweeps: int = 100_000):
    """The MRP Bellman equation by iteration: V ← R + γ P V until the change is below θ. Returns (V, sweeps)."""
    P, R = mdp.P[:, 0, :], mdp.R[:, 0]
    V = torch.zeros(mdp.num_states, dtype=torch.float64)
    for k in range(1, max_sweeps + 1):
        V_new = R + gamma * P @ V
        delta = (V_new - V).abs().max()
        V = V_new
        if delta < theta:
            return V, k
    return V, max_sweeps


def policy_evaluation(mdp: FiniteMDP, pi: torch.Tensor, gamma: float, theta: float = 1e-5,
                      V: torch.Tensor | None = None, max_sweeps: int = 100_000):
    """V_π by iterating V(s) ← Σ_a π(a|s) [r(s,a) + γ Σ_s' p(s'|s,a) V(s')]. Returns (V, sweeps).

    ``max_sweeps`` truncates the evaluation (generalised policy iteration); ``V`` warm-starts it.
    """
    V = torch.zeros(mdp.num_states, dtype=torch.float64) if V is None else V.clone()
    for k in range(1, max_sweeps + 1):
        V_new = (pi * q_from_v(mdp, V, gamma)).sum(-1)
        delta = (V_new - V).abs().max()
        V = V_new
        if delta < theta:
            return V, k
    return V, max_sweeps


def policy_improvement(mdp: FiniteMDP, V: torch.Tensor, gamma: float) -> torch.Tensor:
    """The greedy policy π'(s) = argmax_a Q(s, a) over legal actions, as one-hot rows [S, A]."""
    a_star = greedy(q_from_v(mdp, V, gamma), mdp.legal)
    pi = torch.zeros(mdp.num_states, mdp.num_actions, dtype=torch.float64)
    live = a_star >= 0
    pi[live.nonzero().flatten(), a_star[live]] = 1.0
    return pi


def policy_iteration(mdp: FiniteMDP, gamma: float, theta: float = 1e-5, eval_sweeps: int | None = None,
                     max_iterations: int = 10_000):
    """Policy iteration from the uniform random policy: evaluate, improve, until π is stable.

    With ``eval_sweeps`` k the evaluation is truncated to k sweeps (generalised policy iteration).
    Returns (π*, V*, iterations).
    """
    pi = mdp.random_policy()
    V = None
    for i in range(1, max_iterations + 1):
        V, _ = policy_evaluation(mdp, pi, gamma, theta, V=V, max_sweeps=eval_sweeps or 100_000)
        pi_new = policy_improvement(mdp, V, gamma)
        if torch.equal(pi_new, pi):
            if eval_sweeps is None:
                return pi, V, i
            V_full, _ = policy_evaluation(mdp, pi, gamma, theta, V=V)  # V of the final policy, not a truncation
            if (V_full - V).abs().max() < theta:
                return pi, V_full, i
        pi = pi_new
    return pi, V, max_iterations


def value_iteration(mdp: FiniteMDP, gamma: float, theta: float = 1e-5, max_sweeps: int = 100_000):
    """V ← max_a [r(s,a) + γ Σ_s' p(s'|s,a) V(s')] until the change is below θ. Returns (V*, π*, sweeps)."""
    V = torch.zeros(mdp.num_states, dtype=torch.float64)
    for k in range(1, max_sweeps + 1):
        V_new = v_from_q(q_from_v(mdp, V, gamma), mdp.legal)
        delta = (V_new - V).abs().max()
        V = V_new
        if delta < theta:
            break
    return V, policy_improvement(mdp, V, gamma), k
