"""Players for batched board games and a match between two of them (recipes.mcts, GTP, AlphaZero evaluation).

A player is a function ``act(game, rng) -> (B,) actions`` for the games of a batch that are still going on
(entries of finished games are ignored).
"""

from __future__ import annotations

import numpy as np

from envs.board.base import BLACK, WHITE, BatchedBoard
from modules import gumbel, mcts


def random_player(game: BatchedBoard, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random legal move (pass in Go only when nothing else is legal)."""
    return game.random_actions(rng)


def mcts_player(evaluate, num_simulations: int, *, leaves_per_round: int = 8, temperature: float = 0.0,
                dirichlet=None, select=None, opening_moves: int = 0, pass_after: int = 0,
                settle: bool = False, search: str = "puct", max_considered: int = gumbel.MAX_CONSIDERED):
    """Searches every game of the batch at once (one tree each). search="puct": plays π ∝ N^(1/τ) (τ 0: most
    visited), with τ 1 for the game's first ``opening_moves`` moves (evaluation games that do not all repeat one
    line). search="gumbel": plays Sequential Halving's choice, with Gumbel noise in the first ``opening_moves``
    moves only (afterwards the search's best)."""
    if search not in ("puct", "gumbel"):
        raise ValueError(f"search must be puct or gumbel, got {search!r}")

    def act(game: BatchedBoard, rng: np.random.Generator) -> np.ndarray:
        tree = mcts.new_tree(game, num_simulations + leaves_per_round + 2, pass_after, settle)
        if search == "gumbel":
            noisy = mcts.temperature_schedule(game.move_count, opening_moves, 0.0) > 0
            return gumbel.gumbel_search(tree, evaluate, num_simulations, rng, max_considered=max_considered,
                                        gumbel_scale=np.where(noisy, 1.0, 0.0),
                                        leaves_per_round=leaves_per_round).action
        mcts.search(tree, evaluate, num_simulations, leaves_per_round=leaves_per_round, dirichlet=dirichlet,
                    select=select, rng=rng)
        tau = mcts.temperature_schedule(game.move_count, opening_moves, temperature)
        return mcts.select_actions(tree, tau, rng)

    return act


def match_scores(new_game, me, opponent, games: int, rng: np.random.Generator) -> np.ndarray:
    """Scores (1 win, ½ draw, 0 loss) of ``me`` in ``games`` games against ``opponent``, black in the first half
    (``new_game(n)``: a fresh batch of n games of the board)."""
    half = (games + 1) // 2
    as_black = play_match(new_game(half), me, opponent, rng) if half else np.zeros(0)
    as_white = play_match(new_game(games - half), opponent, me, rng) if games > half else np.zeros(0)
    return np.concatenate([(as_black + 1) / 2, (1 - as_white) / 2])


def play_match(game: BatchedBoard, black, white, rng: np.random.Generator, progress=None) -> np.ndarray:
    """Plays every game of ``game`` (a fresh batch) to its end; returns the winners (+1 black, −1 white, 0 draw)."""
    while not game.done.all():
        live = ~game.done
        actions = np.zeros(game.num_games, np.int64)
        for colour, act in ((BLACK, black), (WHITE, white)):
            games = np.flatnonzero(live & (game.to_play == colour))
            if len(games):
                actions[games] = act(game.take(games), rng)
        game.step(actions, where=live)
        if progress is not None:
            progress(game)
    return game.winner.copy()


# --- Elo (the book's evaluator: each new checkpoint against the previous one) --------------------------------
def elo_k(rating: float) -> float:
    """The usual K factors by rating, as the book's K 32/24/16: 32 below 2100, 24 up to 2400, 16 above."""
    return 32.0 if rating < 2100 else 24.0 if rating < 2400 else 16.0


def elo_update(rating: float, opponent: float, score: float, k: float | None = None) -> float:
    """One game's update: R ← R + K (S − E), E = 1 / (1 + 10^((R_opp − R) / 400)); S 1 win, ½ draw, 0 loss."""
    expected = 1.0 / (1.0 + 10.0 ** ((opponent - rating) / 400.0))
    return rating + (elo_k(rating) if k is None else k) * (score - expected)
