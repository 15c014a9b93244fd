"""Chapter 5: temporal-difference learning, batched over B independent runs.

Every function steps B copies of the environment together; copy b learns its own table (``V[b]`` or
``Q[b]``) for ``num_updates[b]`` steps, so one call runs a whole book table (all runs of all budgets).
A copy that has used its budget keeps stepping, but its table no longer changes.
"""

from __future__ import annotations

import torch

from envs.finite_mdp import FiniteMDP
from modules.exploration import linear_epsilon
from modules.tabular.policies import epsilon_greedy, greedy_random_ties, sample_action, v_from_q


class Runs:
    """Bookkeeping shared by the TD methods: current states, step and episode counters, budgets, ε.

    Budgets are ``num_updates`` (one per run, tensor [B]) or, if ``num_episodes`` is given, a number of
    episodes for every run. ε decays linearly from ``eps_start`` to ``eps_end`` over the budget.
    With ``num_episodes``, ``first_states[b, i]`` and ``first_actions[b, i]`` record where episode i of run b
    started and the action taken there (the maximisation-bias experiments count these).
    """

    def __init__(self, env: FiniteMDP, num_updates: torch.Tensor, *, eps_start: float = 1.0, eps_end: float = 1.0,
                 num_episodes: int | None = None, generator: torch.Generator | None = None, progress=None):
        self.env, self.g, self.bar = env, generator, progress
        self.B = num_updates.shape[0]
        self.rows = torch.arange(self.B)
        self.budget = num_updates.to(torch.int64)
        self.num_episodes = num_episodes
        self.eps_start, self.eps_end = eps_start, eps_end
        self.t = torch.zeros(self.B, dtype=torch.int64)  # updates (steps) done
        self.episodes = torch.zeros(self.B, dtype=torch.int64)  # episodes finished
        self.s = env.sample_initial(self.B, generator)
        self.new_episode = torch.ones(self.B, dtype=torch.bool)
        if num_episodes is not None:
            self.first_actions = torch.full((self.B, num_episodes), -1, dtype=torch.int64)
            self.first_states = torch.full((self.B, num_episodes), -1, dtype=torch.int64)
        self._steps = 0
        self._update_schedule()

    def _update_schedule(self) -> None:
        """``active`` (which runs still learn, bool [B]) and ``epsilon`` (ε of each run, linear in its
        progress through its budget); recomputed once per step, read many times."""
        if self.num_episodes is not None:
            self.active = self.episodes < self.num_episodes
            done = self.episodes / self.num_episodes
        else:
            self.active = self.t < self.budget
            done = self.t / self.budget
        self.epsilon = linear_epsilon(done.double(), self.eps_start, self.eps_end)

    def running(self) -> bool:
        return bool(self.active.any())

    def advance(self, a: torch.Tensor, s_next: torch.Tensor, terminated: torch.Tensor) -> torch.Tensor:
        """Moves every run to S_{t+1}; a run that terminated starts a new episode. Returns the new states."""
        active = self.active
        if self.num_episodes is not None:
            start = self.new_episode & active
            ep = self.episodes.clamp(max=self.num_episodes - 1)
            self.first_actions[self.rows[start], ep[start]] = a[start]
            self.first_states[self.rows[start], ep[start]] = self.s[start]
        self.t += active
        self.episodes += terminated & active
        self.s = torch.where(terminated, self.env.sample_initial(self.B, self.g), s_next)
        self.new_episode = terminated
        self._update_schedule()
        self._steps += 1
        if self.bar is not None and self._steps % 256 == 0:
            self.bar.update(256)
        return self.s


def td0_evaluation(env: FiniteMDP, pi: torch.Tensor, gamma: float, alpha: float, runs: Runs) -> torch.Tensor:
    """TD(0) prediction of V_π: V(S) ← V(S) + α [R + γ V(S') − V(S)]. Returns V, [B, S]."""
    V = torch.zeros(runs.B, env.num_states, dtype=torch.float64)
    rows = runs.rows
    while runs.running():
        s = runs.s
        a = sample_action(pi, s, runs.g)
        s_next, r, term = env.step(s, a, runs.g)
        # ---- the TD(0) update: δ_t = R_{t+1} + γ V(S_{t+1}) − V(S_t) ----
        v_next = torch.where(term, 0.0, V[rows, s_next])  # V = 0 in terminal states
        delta = r + gamma * v_next - V[rows, s]
        V[rows, s] += alpha * delta * runs.active
        runs.advance(a, s_next, term)
    return V


def td0_evaluation_q(env: FiniteMDP, pi: torch.Tensor, gamma: float, alpha: float, runs: Runs) -> torch.Tensor:
    """TD(0) prediction of Q_π: Q(S,A) ← Q(S,A) + α [R + γ Q(S',A') − Q(S,A)], A' ~ π. Returns Q, [B, S, A]."""
    Q = torch.zeros(runs.B, env.num_states, env.num_actions, dtype=torch.float64)
    rows = runs.rows
    a = sample_action(pi, runs.s, runs.g)
    while runs.running():
        s, active = runs.s, runs.active
        s_next, r, term = env.step(s, a, runs.g)
        a_next = sample_action(pi, torch.where(term, s, s_next), runs.g)  # A' ~ π(S'); unused after a terminal S'
        # ---- the update: δ_t = R_{t+1} + γ Q(S_{t+1}, A_{t+1}) − Q(S_t, A_t), Q = 0 in terminal states ----
        q_next = torch.where(term, 0.0, Q[rows, s_next, a_next])
        Q[rows, s, a] += alpha * (r + gamma * q_next - Q[rows, s, a]) * active
        s_new = runs.advance(a, s_next, term)
        a = torch.where(term, sample_action(pi, s_new, runs.g), a_next)
    return Q


def sarsa(env: FiniteMDP, gamma: float, alpha: float, runs: Runs) -> torch.Tensor:
    """SARSA, on-policy TD control with ε-greedy A' chosen before the update. Returns Q, [B, S, A]."""
    Q = torch.zeros(runs.B, env.num_states, env.num_actions, dtype=torch.float64)
    rows, legal = runs.rows, env.legal
    a = epsilon_greedy(Q[rows, runs.s], legal[runs.s], runs.epsilon, runs.g)
    while runs.running():
        s, active = runs.s, runs.active
        s_next, r, term = env.step(s, a, runs.g)
        a_next = epsilon_greedy(Q[rows, s_next], legal[s_next], runs.epsilon, runs.g)  # A' ~ ε-greedy(Q)(S')
        # ---- the SARSA update: Q(S,A) ← Q(S,A) + α [R + γ Q(S',A') − Q(S,A)] ----
        q_next = torch.where(term, 0.0, Q[rows, s_next, a_next])
        Q[rows, s, a] += alpha * (r + gamma * q_next - Q[rows, s, a]) * active
        s_new = runs.advance(a, s_next, term)
        a = torch.where(term, epsilon_greedy(Q[rows, s_new], legal[s_new], runs.epsilon, runs.g), a_next)
    return Q


def q_learning(env: FiniteMDP, gamma: float, alpha: float, runs: Runs, double: bool = False):
    """Q-learning (off-policy TD control); ``double=True`` gives Double Q-learning.

    Q-learning:        Q(S,A) ← Q(S,A) + α [R + γ max_a Q(S',a) − Q(S,A)]
    Double Q-learning: with probability ½ update Q1 toward R + γ Q2(S', argmax_a Q1(S',a)), else the
                       mirror image; act ε-greedily on (Q1 + Q2) / 2.
    Returns Q, [B, S, A] (for Double Q, the mean of Q1 and Q2).
    """
    shape = (runs.B, env.num_states, env.num_actions)
    Q1 = torch.zeros(shape, dtype=torch.float64)
    Q2 = torch.zeros(shape, dtype=torch.float64) if double else Q1
    rows, legal = runs.rows, env.legal
    while runs.running():
        s, active = runs.s, runs.active
        q_act = (Q1[rows, s] + Q2[rows, s]) / 2 if double else Q1[rows, s]
        a = epsilon_greedy(q_act, legal[s], runs.epsilon, runs.g)
        s_next, r, term = env.step(s, a, runs.g)
        # (the value of a terminal state is 0; torch.where keeps γ in float64, unlike γ · bool-mask)
        if not double:
            # ---- the Q-learning update: target R + γ max_a' Q(S', a') ----
            target = r + gamma * torch.where(term, 0.0, v_from_q(Q1[rows, s_next], legal[s_next]))
            Q1[rows, s, a] += alpha * (target - Q1[rows, s, a]) * active
        else:
            # ---- the Double Q-learning update: one table selects A*, the other evaluates it ----
            coin = torch.rand(runs.B, generator=runs.g) < 0.5
            a1 = greedy_random_ties(Q1[rows, s_next], legal[s_next], runs.g)
            a2 = greedy_random_ties(Q2[rows, s_next], legal[s_next], runs.g)
            target1 = r + gamma * torch.where(term, 0.0, Q2[rows, s_next, a1])
            target2 = r + gamma * torch.where(term, 0.0, Q1[rows, s_next, a2])
            Q1[rows, s, a] += alpha * (target1 - Q1[rows, s, a]) * (active & coin)
            Q2[rows, s, a] += alpha * (target2 - Q2[rows, s, a]) * (active & ~coin)
        runs.advance(a, s_next, term)
    return (Q1 + Q2) / 2 if double else Q1


class NStepBuffer:
    """Each run's last n transitions (S_t, A_t, R_{t+1}), oldest first, for the n-step methods."""

    def __init__(self, B: int, n: int, gamma: float):
        self.n, self.gamma = n, gamma
        self.s = torch.zeros(B, n, dtype=torch.int64)
        self.a = torch.zeros(B, n, dtype=torch.int64)
        self.r = torch.zeros(B, n, dtype=torch.float64)
        self.length = torch.zeros(B, dtype=torch.int64)  # transitions waiting in each run's buffer
        self._rows, self._slots = torch.arange(B), torch.arange(n)
        self._gammas = gamma ** torch.arange(n, dtype=torch.float64)  # 1, γ, …, γ^{n−1}

    def push(self, s: torch.Tensor, a: torch.Tensor, r: torch.Tensor) -> None:
        at = self.length.clamp(max=self.n - 1)
        self.s[self._rows, at], self.a[self._rows, at], self.r[self._rows, at] = s, a, r
        self.length.add_(1)

    def _oldest(self, bootstrap: torch.Tensor):
        """(S_t, A_t, G) of each run's oldest transition: G = Σ_k γ^k R_{t+k+1} over the waiting rewards,
        plus γ^(number waiting) · bootstrap."""
        waiting = self._slots < self.length.unsqueeze(-1)
        G = (self.r * self._gammas * waiting).sum(-1) + self.gamma ** self.length.double() * bootstrap
        return self.s[:, 0], self.a[:, 0], G

    def _drop_oldest(self, mask: torch.Tensor) -> None:
        for buf in (self.s, self.a, self.r):
            buf.copy_(torch.where(mask.unsqueeze(-1), buf.roll(-1, dims=1), buf))
        self.length.sub_(mask.long())

    def updates(self, active: torch.Tensor, terminated: torch.Tensor, bootstrap: torch.Tensor):
        """The updates due after a step, in order, as (mask, S_t, A_t, G_{t:t+n}): the bootstrapped one of
        the runs with n transitions waiting, then, for runs whose episode ended, every waiting transition
        with its plain return (no bootstrap). Apply each before taking the next."""
        full = active & ~terminated & (self.length == self.n)
        yield (full, *self._oldest(bootstrap))
        self._drop_oldest(full)
        no_bootstrap = torch.zeros_like(bootstrap)
        for _ in range(self.n):
            flush = active & terminated & (self.length > 0)
            if not flush.any():
                break
            yield (flush, *self._oldest(no_bootstrap))
            self._drop_oldest(flush)
        self.length.mul_(~terminated)


def n_step_td(env: FiniteMDP, pi: torch.Tensor, gamma: float, alpha: float, n: int, runs: Runs) -> torch.Tensor:
    """n-step TD prediction of V_π: V(S_t) ← V(S_t) + α [G_{t:t+n} − V(S_t)], where
    G_{t:t+n} = R_{t+1} + γ R_{t+2} + … + γ^{n−1} R_{t+n} + γ^n V(S_{t+n}). n = 1 is TD(0). Returns V, [B, S]."""
    V = torch.zeros(runs.B, env.num_states, dtype=torch.float64)
    rows, buf = runs.rows, NStepBuffer(runs.B, n, gamma)
    while runs.running():
        s, active = runs.s, runs.active
        a = sample_action(pi, s, runs.g)
        s_next, r, term = env.step(s, a, runs.g)
        buf.push(s, a, r)
        # ---- the n-step TD update of the oldest waiting state(s) ----
        for mask, s0, _, G in buf.updates(active, term, V[rows, s_next]):
            V[rows, s0] += alpha * (G - V[rows, s0]) * mask
        runs.advance(a, s_next, term)
    return V


def n_step_sarsa(env: FiniteMDP, gamma: float, alpha: float, n: int, runs: Runs) -> torch.Tensor:
    """n-step SARSA: Q(S_t,A_t) ← Q(S_t,A_t) + α [G_{t:t+n} − Q(S_t,A_t)], where
    G_{t:t+n} = R_{t+1} + γ R_{t+2} + … + γ^{n−1} R_{t+n} + γ^n Q(S_{t+n}, A_{t+n}).

    The last n transitions of each run wait in a buffer; when an episode ends the remaining ones are
    updated with the plain return (no bootstrap). n = 1 is SARSA. Returns Q, [B, S, A].
    """
    Q = torch.zeros(runs.B, env.num_states, env.num_actions, dtype=torch.float64)
    rows, legal, buf = runs.rows, env.legal, NStepBuffer(runs.B, n, gamma)
    a = epsilon_greedy(Q[rows, runs.s], legal[runs.s], runs.epsilon, runs.g)
    while runs.running():
        s, active = runs.s, runs.active
        s_next, r, term = env.step(s, a, runs.g)
        a_next = epsilon_greedy(Q[rows, s_next], legal[s_next], runs.epsilon, runs.g)
        buf.push(s, a, r)
        # ---- the n-step update: bootstrapped when n transitions wait, plain returns at an episode's end ----
        for mask, s0, a0, G in buf.updates(active, term, Q[rows, s_next, a_next]):
            Q[rows, s0, a0] += alpha * (G - Q[rows, s0, a0]) * mask
        s_new = runs.advance(a, s_next, term)
        a = torch.where(term, epsilon_greedy(Q[rows, s_new], legal[s_new], runs.epsilon, runs.g), a_next)
    return Q
