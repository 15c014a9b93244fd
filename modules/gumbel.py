"""Gumbel AlphaZero's search (Danihelka et al., "Policy improvement by planning with Gumbel", ICLR 2022) on the
batched tree of modules/mcts.py: the same descents, expansions and backups, other rules at the root and inside.

    out = gumbel_search(tree, evaluate, 16, rng)   # a fresh tree per move (no tree reuse)
    out.action     # (B,) the move to play: what Sequential Halving left at the root
    out.policy     # (B, A) π' = softmax(logits + σ(completed Q)), the policy target
    out.value      # (B,) Σ_a π'(a) · completed Q(a), the improved policy's value at the root

Root: g(a) ~ Gumbel(0, scale) for every legal action; the m = min(max_considered, legal) actions with the largest
g(a) + logits(a) are considered (a sample without replacement from the prior). Sequential Halving spends the
simulations in phases: each phase gives every action still in an equal share of visits (a descent takes the kept
action with the fewest, the best scored first), then the better half by g + logits + σ(q̂) stays. The move played
is the best scored of the most visited survivors, so with scale 1 it is a sample that the search improved, with
scale 0 the search's best.

    σ(q̂) = (c_visit + max_b N(b)) · c_scale · q̂,   q̂: completed Q, min-max normalised over the node's actions
    completed Q(a) = Q(a) = W / N where N(a) > 0, else v_mix, the node's value mixed with the visited Q:
    v_mix = (v̂ + Σ_b N(b) · Σ_{a visited} P(a) Q(a) / Σ_{a visited} P(a)) / (1 + Σ_b N(b))

Inside the tree (deterministic): a* = argmax_a π'(a) − N(a) / (1 + Σ_b N(b)), which makes the visits follow π'.
Every Q is for the player to move at the node, as W in modules/mcts.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from modules import mcts

MAX_CONSIDERED, GUMBEL_SCALE, C_VISIT, C_SCALE = 16, 1.0, 50.0, 0.1  # the paper's and mctx's defaults
NEVER = np.iinfo(np.int64).max // 2  # a phase start no simulation reaches


@dataclass
class GumbelOut:
    action: np.ndarray  # (B,) the move the search chose (−1 where the root is over)
    policy: np.ndarray  # (B, A) the improved policy π' over the root's legal actions
    value: np.ndarray  # (B,) Σ π' · completed Q: the root's value under π', for the player to move (0 where over)


def logits_of(prior: np.ndarray) -> np.ndarray:
    """log P, finite (a legal action the network gave 0 gets a very negative logit, not −∞)."""
    return np.log(np.maximum(prior, 1e-30))


def completed_q(n: np.ndarray, w: np.ndarray, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(rows, A) Q(a) where visited, else v_mix (the module docstring); ``v`` (rows,) is v̂ of each node."""
    n = n.astype(np.float32)
    visited = n > 0
    q = np.where(visited, w / np.maximum(n, 1), 0.0)
    total = n.sum(-1)
    p_seen = np.where(visited, p, 0.0).sum(-1)
    mean_q = np.where(p_seen > 0, np.where(visited, p * q, 0.0).sum(-1) / np.maximum(p_seen, 1e-12), 0.0)
    v_mix = (v + total * mean_q) / (1 + total)
    return np.where(visited, q, v_mix[:, None]).astype(np.float32)


def sigma(q: np.ndarray, n: np.ndarray, legal: np.ndarray | None = None, c_visit=C_VISIT, c_scale=C_SCALE):
    """σ(q̂) of completed Q-values ``q`` (rows, A), q̂ min-max normalised over the legal actions of each row."""
    mask = np.ones_like(q, bool) if legal is None else legal
    lo = np.where(mask, q, np.inf).min(-1, keepdims=True)
    hi = np.where(mask, q, -np.inf).max(-1, keepdims=True)
    q_hat = np.where(mask, (q - lo) / np.maximum(hi - lo, 1e-8), 0.0)
    return (c_visit + n.max(-1, keepdims=True)) * c_scale * q_hat


def improved_policy(n, w, p, v, legal, c_visit=C_VISIT, c_scale=C_SCALE) -> np.ndarray:
    """π' = softmax(logits + σ(completed Q)) over the legal actions of each row (rows, A)."""
    z = logits_of(p) + sigma(completed_q(n, w, p, v), n, legal, c_visit, c_scale)
    z = np.where(legal, z, -np.inf)
    z = z - z.max(-1, keepdims=True)
    e = np.where(legal, np.exp(z), 0.0)
    return (e / np.maximum(e.sum(-1, keepdims=True), 1e-30)).astype(np.float32)


def interior(c_visit=C_VISIT, c_scale=C_SCALE):
    """The deterministic rule below the root: argmax π'(a) − N(a) / (1 + Σ N), as a selection rule for
    mcts.search (illegal actions are masked there)."""

    def score(n, w, p, v):
        legal = p > 0
        pi = improved_policy(n, w, p, v, legal, c_visit, c_scale)
        return pi - n / (1.0 + n.sum(-1, keepdims=True))

    return score


@lru_cache(maxsize=None)
def halving_phases(m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Sequential Halving of ``n`` simulations over ``m`` considered actions: the simulation where each phase starts,
    and how many actions it keeps. Phase k keeps max(2, m // 2^k) actions and gives each max(1, n // (⌈log2 m⌉ ·
    kept)) more visits; once the phases are spent, phases of the last two go on until the n simulations are used."""
    if m <= 1:
        return np.zeros(1, np.int64), np.ones(1, np.int64)  # one action: nothing to halve
    rounds = int(np.ceil(np.log2(m)))
    starts, kept, used, k = [], [], 0, m
    while used < n:
        starts.append(used)
        kept.append(k)
        used += k * max(1, n // (rounds * k))
        k = max(2, k // 2)
    return np.asarray(starts, np.int64), np.asarray(kept, np.int64)


class _Root:
    """The root's Gumbel draws, considered actions and Sequential Halving in every game: picks each descent's root
    action (``mcts.search``'s ``root_rule``) and, at the end, the move and π'.

    Within a phase a descent visits the kept action with the fewest visits (this round's pending ones included),
    the best scored first, so the kept actions share the phase's visits evenly even when a descent collides with
    another and is taken again; when a phase starts, the better half (by g + logits + σ(q̂)) of the kept actions
    stays."""

    def __init__(self, tree: mcts.Tree, games: np.ndarray, budget: np.ndarray, rng, max_considered: int,
                 scale: float, c_visit: float, c_scale: float):
        self.c_visit, self.c_scale = c_visit, c_scale
        A = tree.prior.shape[2]
        legal = tree.legal[:, 0]
        self.g = np.zeros((tree.num_games, A), np.float32)
        scale = np.broadcast_to(np.asarray(scale, np.float32), (tree.num_games,))[games]
        if (scale > 0).any():
            self.g[games] = scale[:, None] * rng.gumbel(size=(len(games), A))
        key = np.where(legal, self.g + logits_of(tree.prior[:, 0]), -np.inf)
        m = np.minimum(legal.sum(-1), max_considered)
        rank = np.argsort(np.argsort(-key, axis=-1, kind="stable"), axis=-1)  # 0 = the largest g + logits
        self.kept = legal & (rank < m[:, None])  # phase 0 keeps every considered action
        # each game's phases as rows padded to the longest: the simulation each starts at (never, past the last)
        # and the actions it keeps
        phases = [halving_phases(int(m[b]), int(budget[b])) for b in games]
        P = max((len(starts) for starts, _ in phases), default=1)
        self.starts = np.full((tree.num_games, P), NEVER, np.int64)
        self.keeps = np.zeros((tree.num_games, P), np.int64)
        for b, (starts, kept) in zip(games, phases):
            self.starts[b, :len(starts)], self.keeps[b, :len(kept)] = starts, kept
        self.phase = np.zeros(tree.num_games, np.int64)

    def round_limit(self, games: np.ndarray, done: np.ndarray) -> int:
        """Descents until the first of ``games`` reaches a new phase: its halving needs the values of the last."""
        starts = self.starts[games]
        ahead = np.where(starts > done[:, None], starts, NEVER).min(-1, initial=NEVER)
        return int((ahead - done).min(initial=NEVER))

    def scores(self, tree: mcts.Tree, games: np.ndarray, pending=0) -> np.ndarray:
        """g + logits + σ(q̂) of the root actions of ``games``; ``pending`` visits (their virtual loss) are taken out
        of N and W first, so that only backed-up values rank."""
        n = tree.visits[games, 0] - pending
        w, p, v = tree.value_sum[games, 0] + pending, tree.prior[games, 0], tree.node_value[games, 0]
        q = completed_q(n, w, p, v)
        return self.g[games] + logits_of(p) + sigma(q, n, tree.legal[games, 0], self.c_visit, self.c_scale)

    def _halve(self, tree: mcts.Tree, games: np.ndarray, simulation: np.ndarray, pending) -> None:
        """Starts the phase each game's simulation has reached: its kept actions shrink to the best scored."""
        phase = (self.starts[games] <= simulation[:, None]).sum(-1) - 1
        new = phase > self.phase[games]
        if not new.any():
            return
        j, b = np.flatnonzero(new), games[new]
        self.phase[b] = phase[j]
        s = np.where(self.kept[b], self.scores(tree, b, pending[j]), -np.inf)
        rank = np.argsort(np.argsort(-s, axis=-1, kind="stable"), axis=-1)  # 0 = the best scored
        self.kept[b] = self.kept[b] & (rank < self.keeps[b, phase[j]][:, None])

    def __call__(self, tree: mcts.Tree, games: np.ndarray, simulation: np.ndarray, pending) -> np.ndarray:
        self._halve(tree, games, simulation, pending)
        kept = self.kept[games]
        n = np.where(kept, tree.visits[games, 0], np.iinfo(np.int32).max)  # pending visits count here
        fewest = kept & (n == n.min(-1, keepdims=True))
        return np.where(fewest, self.scores(tree, games, pending), -np.inf).argmax(-1)

    def result(self, tree: mcts.Tree, games: np.ndarray) -> GumbelOut:
        """The move: the best scored of the most visited actions still kept; π' from the root's statistics."""
        B, A = tree.num_games, tree.prior.shape[2]
        action, policy, value = np.full(B, -1, np.int64), np.zeros((B, A), np.float32), np.zeros(B, np.float32)
        if len(games):
            kept = self.kept[games]
            n = np.where(kept, tree.visits[games, 0], -1)
            most = kept & (n == n.max(-1, keepdims=True))
            action[games] = np.where(most, self.scores(tree, games), -np.inf).argmax(-1)
            n, w, p, v = (tree.visits[games, 0], tree.value_sum[games, 0], tree.prior[games, 0],
                          tree.node_value[games, 0])
            policy[games] = improved_policy(n, w, p, v, tree.legal[games, 0], self.c_visit, self.c_scale)
            value[games] = (policy[games] * completed_q(n, w, p, v)).sum(-1)
        return GumbelOut(action, policy, value)


def gumbel_search(tree: mcts.Tree, evaluate, num_simulations, rng: np.random.Generator, *,
                  max_considered: int = MAX_CONSIDERED, gumbel_scale: float = GUMBEL_SCALE, leaves_per_round: int = 8,
                  c_visit: float = C_VISIT, c_scale: float = C_SCALE) -> GumbelOut:
    """Gumbel search of every game of ``tree`` whose root is not over, ``num_simulations`` each (one count, or one
    per game; ``gumbel_scale`` too: 0 plays the search's best); the tree must be fresh (its roots unvisited:
    Sequential Halving counts the root's visits)."""
    budget = np.broadcast_to(np.asarray(num_simulations, np.int64), (tree.num_games,))
    live = np.flatnonzero(~tree.terminal[:, 0] & (budget > 0))
    if tree.visits[live, 0].any():
        raise ValueError("gumbel_search needs fresh roots (mcts.reset_game); it does not reuse a tree")
    mcts.expand_roots(tree, live, evaluate)  # the root's prior first: the Gumbel draws rank it
    root = _Root(tree, live, budget, rng, max_considered, gumbel_scale, c_visit, c_scale)
    mcts.search(tree, evaluate, budget, leaves_per_round=leaves_per_round, select=interior(c_visit, c_scale),
                rng=rng, root_rule=root)
    return root.result(tree, live)
