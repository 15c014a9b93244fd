"""modules/rating.py: the Bradley-Terry Elo fit recovers known ratings from simulated games, holds the fixed players,
and keeps a player that won or lost every game finite."""

import numpy as np
import pytest

from modules.rating import expected_score, fit_elo, tally

RUNGS = {"r0": -300.0, "r1": -150.0, "r2": 0.0, "r3": 100.0, "r4": 200.0}


def simulate(truth: dict, pairs, games: int, rng, draw: float = 0.0) -> list:
    """Record rows of ``games`` games per pair, each won with its Elo probability (a share ``draw`` drawn)."""
    rows = []
    for p, q in pairs:
        e = expected_score(truth[p], truth[q])
        outcome = rng.random(games)
        drawn = outcome < draw  # a draw is worth ½, so a win now comes with probability e − draw/2
        won = ~drawn & (outcome < draw + (e - draw / 2))
        rows.append(tally(p, q, np.where(drawn, 0.5, won.astype(float))))
    return rows


def test_expected_score_and_tally():
    assert expected_score(0, 0) == 0.5 and expected_score(400, 0) == pytest.approx(10 / 11)
    assert tally("a", "b", [1, 1, 0.5, 0]) == ("a", "b", 2, 1, 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_known_ratings_are_recovered_jointly_with_the_rungs_fixed(seed):
    """Five networks, each against the rungs and the previous network (as the evaluator plays them): every fitted
    rating within three standard errors of the truth, and those errors small."""
    rng = np.random.default_rng(seed)
    nets = {f"net{k}": v for k, v in enumerate([-250.0, -80.0, 40.0, 180.0, 350.0])}
    truth = {**RUNGS, **nets}
    pairs = [(n, r) for n in nets for r in RUNGS] + [(f"net{k}", f"net{k - 1}") for k in range(1, 5)]
    fit = fit_elo(simulate(truth, pairs, 200, rng, draw=0.1), RUNGS)
    for name, rating in RUNGS.items():
        assert fit.ratings[name] == rating and fit.se[name] == 0.0  # the fixed players stay fixed
    for name, rating in nets.items():
        assert 0 < fit.se[name] < 40, (name, fit.se[name])
        assert abs(fit.ratings[name] - rating) < 3 * fit.se[name], (name, fit.ratings[name], rating)


def test_games_between_free_players_link_them():
    """A network that never met a rung is rated through the one that did."""
    rng = np.random.default_rng(0)
    truth = {**RUNGS, "a": 100.0, "b": 300.0}
    fit = fit_elo(simulate(truth, [("a", r) for r in RUNGS] + [("b", "a")], 400, rng), RUNGS)
    assert abs(fit.ratings["b"] - 300.0) < 3 * fit.se["b"] and fit.se["b"] > fit.se["a"]


def test_a_player_that_won_or_lost_every_game_is_finite_beyond_the_rungs():
    fit = fit_elo([tally("best", r, np.ones(50)) for r in RUNGS] + [tally("worst", r, np.zeros(50)) for r in RUNGS],
                  RUNGS)
    assert np.isfinite(fit.ratings["best"]) and fit.ratings["best"] > max(RUNGS.values()) + 200
    assert np.isfinite(fit.ratings["worst"]) and fit.ratings["worst"] < min(RUNGS.values()) - 200
    # the prior bounds it: a wider prior lets it go further, never to infinity
    wide = fit_elo([tally("best", r, np.ones(50)) for r in RUNGS], RUNGS, prior_sd=4000.0)
    assert fit.ratings["best"] < wide.ratings["best"] < np.inf


def test_draws_count_half_and_equal_scores_mean_equal_ratings():
    fit = fit_elo([("a", "r2", 0, 40, 0), ("b", "r3", 10, 0, 10)], RUNGS)
    assert fit.ratings["a"] == pytest.approx(0.0, abs=1e-6) and fit.ratings["b"] == pytest.approx(100.0, abs=1.0)
    assert fit_elo([], RUNGS).ratings == RUNGS  # nothing to fit: the fixed ratings
