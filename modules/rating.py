"""Elo ratings by maximum likelihood (a Bradley-Terry fit) over a record of games, some players' ratings held fixed.

    P(i beats j) = 1 / (1 + 10^(−(R_i − R_j) / 400)),   a draw counted as half a win and half a loss
    R_free = argmax  Σ_games [s log P + (1 − s) log(1 − P)]  −  Σ_free (R − m)² / (2 σ²)

The fixed players (e.g. reference opponents whose ratings were measured once) anchor the scale; every other player
of the record is free, and all free players are fitted jointly, so games between two free players link them. The
Gaussian prior (mean m, standard deviation σ, weak) keeps a player that won or lost every game finite. The objective
is concave, so Newton's method finds its one maximum; the standard errors are those of the curvature there.

A record is a list of rows ``(player, opponent, wins, draws, losses)``, the counts from the player's side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

C = np.log(10.0) / 400.0  # P = σ(C·Δ): Elo points to the logistic's natural units
PRIOR_SD = 1000.0


@dataclass
class Fit:
    ratings: dict[str, float]  # every player of the record and every fixed player
    se: dict[str, float]  # standard errors (0 for the fixed players)


def tally(player: str, opponent: str, scores) -> tuple[str, str, int, int, int]:
    """One record row from a match's scores (1 win, ½ draw, 0 loss) from ``player``'s side."""
    scores = np.asarray(scores, np.float64)
    return (player, opponent, int((scores == 1).sum()), int((scores == 0.5).sum()), int((scores == 0).sum()))


def expected_score(rating: float, opponent: float) -> float:
    """P(win) + ½ P(draw) of a player rated ``rating`` against one rated ``opponent``."""
    return float(1.0 / (1.0 + 10.0 ** ((opponent - rating) / 400.0)))


def fit_elo(record, fixed: dict[str, float], *, prior_mean: float = 0.0, prior_sd: float = PRIOR_SD,
            tol: float = 1e-6, max_iter: int = 200) -> Fit:
    """The maximum-likelihood Elo of every player of ``record`` not in ``fixed`` (rows (player, opponent, wins,
    draws, losses)), the ``fixed`` ratings held, a Gaussian prior N(prior_mean, prior_sd²) on each free rating."""
    rows = [r for r in record if r[2] + r[3] + r[4] > 0]
    free = list(dict.fromkeys(name for r in rows for name in r[:2] if name not in fixed))
    if not free:
        return Fit(dict(fixed), {name: 0.0 for name in fixed})
    index, F = {name: k for k, name in enumerate(free)}, len(free)
    # each side of a row: its free player's index (−1: a fixed player, whose rating is ``held``)
    sides = [(np.array([index.get(r[c], -1) for r in rows]), np.array([fixed.get(r[c], 0.0) for r in rows]))
             for c in (0, 1)]
    n = np.array([r[2] + r[3] + r[4] for r in rows], np.float64)
    s = np.array([r[2] + 0.5 * r[3] for r in rows], np.float64) / n  # mean score of the row's player
    precision = 1.0 / prior_sd ** 2

    def margin(x):  # C (R_player − R_opponent) per row
        (i, held_i), (j, held_j) = sides
        return C * (np.where(i >= 0, x[i], held_i) - np.where(j >= 0, x[j], held_j))

    def objective(x):
        d = margin(x)  # log P = −log(1 + e^(−d)), log(1 − P) = −log(1 + e^d)
        ll = -n * (s * np.logaddexp(0.0, -d) + (1 - s) * np.logaddexp(0.0, d))
        return ll.sum() - 0.5 * precision * ((x - prior_mean) ** 2).sum()

    def gradient_and_curvature(x):
        """∂ of the objective and −∂² (positive definite: the prior adds its precision)."""
        p = 1.0 / (1.0 + np.exp(-margin(x)))
        g, h = C * n * (s - p), C * C * n * p * (1 - p)
        grad, curv = -precision * (x - prior_mean), precision * np.eye(F)
        (i, _), (j, _) = sides
        for idx, sign in ((i, 1.0), (j, -1.0)):
            on = idx >= 0
            np.add.at(grad, idx[on], sign * g[on])
            np.add.at(curv, (idx[on], idx[on]), h[on])
        both = (i >= 0) & (j >= 0)
        np.add.at(curv, (i[both], j[both]), -h[both])
        np.add.at(curv, (j[both], i[both]), -h[both])
        return grad, curv

    x = np.full(F, float(prior_mean))
    for _ in range(max_iter):
        grad, curv = gradient_and_curvature(x)
        step = np.linalg.solve(curv, grad)
        before, t = objective(x), 1.0
        while objective(x + t * step) < before - 1e-12 and t > 1e-6:  # halve a step that overshoots
            t /= 2
        x = x + t * step
        if np.abs(t * step).max() < tol:
            break
    cov = np.linalg.inv(gradient_and_curvature(x)[1])
    ratings = {**dict(fixed), **{name: float(x[k]) for k, name in enumerate(free)}}
    se = {**{name: 0.0 for name in fixed}, **{name: float(np.sqrt(cov[k, k])) for k, name in enumerate(free)}}
    return Fit(ratings, se)
