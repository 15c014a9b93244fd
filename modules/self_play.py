"""AlphaZero self-play (book 14.3): a batch of games played to the end by MCTS with one network, every leaf of every
game evaluated in one call; each position becomes a training example (s, π, z).

    out = play_games(Gomoku(32, 9, 5), network_evaluator(net), num_simulations=200, rng=rng)
    out.positions          # TensorDict [P]: stones, black_to_play, π, z (outcome, mover's view), policy_weight

Per move, in every game still going on, with search="puct" (the book's): search (tree reuse: the subtree below the
move played is kept; Dirichlet noise ε, α on the root prior), record (s, π = N(root, ·) / Σ N), draw the move from
π^(1/τ) with τ 1 for the first ``opening_moves`` moves and then τ → 0. With search="gumbel" (modules/gumbel.py): a
fresh tree per move, π = the improved policy π', and the move Sequential Halving chose among Gumbel-sampled actions
(the Gumbel noise, of scale ``gumbel_scale``, is the exploration: no Dirichlet noise, no τ). Then resign (Go) when
the root value is below the threshold after ``resign_after`` moves, except in the ``playout_fraction`` of games
played out to calibrate it.

Playout cap randomisation (KataGo): each move of each game is a full search (``num_simulations``, root noise) with
probability ``full_search_prob``, else a fast one (``fast_simulations``, no noise) that only moves the game on. Every
position is stored, its z trains the value; policy_weight is 1 for full-search positions and 0 for the others,
whose π the loss leaves out (modules/az_loss.py).

``random_moves`` k > 0: the first k moves of every game are uniformly random among the root's legal moves (those the
search may play) instead of the search's choice; their positions are still searched and stored (π from the search, z
from the game), so openings that a sharp policy never plays are played and learned.

The value target is the game's outcome z (the book's), or with ``search_value_weight`` λ > 0 the mix
(1 − λ) · z + λ · v, v the root search's value of the move's position (Gumbel: Σ π' · completed Q, the improved
policy's value; PUCT: the root's mean value W / N), both for the player to move. z is the outcome of the noisy
self-play that followed, v what the search expected from there: a position whose only good reply self-play's noise
often misses has a z that flatters the side that threatened it, and v corrects it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from envs.board.base import BatchedBoard
from modules import gumbel, mcts
from modules.az_data import positions


@dataclass
class Resignation:
    """The book's resignation (Go): threshold −0.88 after move 40, 10% of games played out, the threshold moved
    toward 5% false positives (games a player would have resigned and then won)."""

    threshold: float = -0.88
    after_moves: int = 40
    playout_fraction: float = 0.1
    target_false_positives: float = 0.05
    enabled: bool = True

    def calibrate(self, winner_min_values: list[float], min_games: int = 20) -> float:
        """Sets the threshold so that ``target_false_positives`` of the played-out games' winners fell below it
        (their lowest root value after ``after_moves``); kept in [−0.99, −0.5]. Returns the threshold."""
        if len(winner_min_values) >= min_games:
            q = float(np.quantile(np.asarray(winner_min_values), self.target_false_positives))
            self.threshold = float(np.clip(q, -0.99, -0.5))
        return self.threshold


@dataclass
class SelfPlayGames:
    positions: object  # TensorDict [P]
    winners: np.ndarray  # (G,) +1 black, −1 white, 0 draw
    lengths: np.ndarray  # (G,) moves
    resigned: np.ndarray  # (G,) bool
    sgf: list[str] = field(default_factory=list)
    played_out: int = 0  # games kept from resigning to check the threshold
    false_positives: int = 0  # of those, games that a player would have resigned and then won
    winner_min_values: list = field(default_factory=list)  # the winners' lowest root values in those games


def play_games(game: BatchedBoard, evaluate, *, num_simulations: int, rng: np.random.Generator,
               leaves_per_round: int = 8, dirichlet: tuple[float, float] | None = (mcts.DIRICHLET_EPSILON,
                                                                                     mcts.DIRICHLET_ALPHA),
               opening_moves: int = 16, resignation: Resignation | None = None, sgf_games: int = 1,
               names=("black", "white"), pass_after: int = 0, settle: bool = False, search: str = "puct",
               max_considered: int = gumbel.MAX_CONSIDERED, gumbel_scale: float = gumbel.GUMBEL_SCALE,
               full_search_prob: float = 1.0, fast_simulations: int = 0,
               search_value_weight: float = 0.0, random_moves: int = 0) -> SelfPlayGames:
    """Plays every game of ``game`` (a fresh batch) to its end; returns its positions and outcomes."""
    if search not in ("puct", "gumbel"):
        raise ValueError(f"search must be puct or gumbel, got {search!r}")
    if not 0 <= search_value_weight <= 1 or random_moves < 0:
        raise ValueError(f"search_value_weight must be in [0, 1] and random_moves >= 0, got {search_value_weight!r} "
                         f"and {random_moves!r}")
    B, N = game.num_games, game.size
    capacity = 2 * num_simulations + 2 * leaves_per_round + 2  # kept subtree + this move's simulations
    tree = mcts.new_tree(game, capacity, pass_after, settle)
    resign = resignation is not None and resignation.enabled
    may_resign = ~(rng.random(B) < resignation.playout_fraction) if resign else np.zeros(B, bool)
    lowest = np.full((B, 2), np.inf)  # lowest root value after after_moves, per game and colour (0 black, 1 white)
    resigned = np.zeros(B, bool)
    record = {"stones": [], "pi": [], "game": [], "to_play": [], "full": [], "v": []}
    while not game.done.all():
        live = ~game.done
        full = rng.random(B) < full_search_prob if full_search_prob < 1 else np.ones(B, bool)
        sims = np.where(full, num_simulations, fast_simulations)
        g = np.flatnonzero(live)
        if search == "gumbel":  # a fresh tree: Sequential Halving starts from an unvisited root
            tree = mcts.new_tree(game, num_simulations + leaves_per_round + 2, pass_after, settle)
            out = gumbel.gumbel_search(tree, evaluate, sims, rng, max_considered=max_considered,
                                       gumbel_scale=gumbel_scale, leaves_per_round=leaves_per_round)
            pi, actions, v = out.policy[g], out.action, out.value[g]
        else:
            for b in np.flatnonzero(live & (tree.num_nodes + num_simulations + leaves_per_round + 1 > capacity)):
                mcts.reset_game(tree, b, game.take([b]))  # tree reuse would overflow: search this move afresh
            mcts.search(tree, evaluate, sims, leaves_per_round=leaves_per_round, dirichlet=dirichlet, rng=rng,
                        noise_games=full)
            visits = tree.root_visits()[g].astype(np.float32)
            pi = visits / np.maximum(visits.sum(-1, keepdims=True), 1)
            v = tree.root_value()[g]
            actions = mcts.select_actions(tree, mcts.temperature_schedule(game.move_count, opening_moves), rng)
        if random_moves and (r := np.flatnonzero(live & (game.move_count < random_moves))).size:
            u = np.where(tree.legal[r, 0], rng.random((len(r), tree.legal.shape[2])), -1.0)  # the searched root's
            actions[r] = u.argmax(-1)  # uniform over the moves the search may play (Go: its pass rules), not its pick
        c = game.to_play[g]
        record["stones"].append((game.history[g] * c[:, None, None]).reshape(len(g), -1, N, N))
        record["pi"].append(pi)
        record["game"].append(g)
        record["to_play"].append(c)
        record["full"].append(full[g])
        record["v"].append(v)
        if resign:
            value = tree.root_value()
            late = live & (game.move_count >= resignation.after_moves)
            colour = (game.to_play == -1).astype(int)
            low = late & (value < lowest[np.arange(B), colour])
            lowest[np.flatnonzero(low), colour[low]] = value[low]
            quit_now = late & may_resign & (value < resignation.threshold)
            if quit_now.any():
                game.resign(np.flatnonzero(quit_now))
                resigned |= quit_now
        game.step(actions, where=~game.done)
        if search == "puct":
            tree = mcts.advance(tree, actions, game)
        tree.terminal[game.done, 0] = True  # a resigned game's root: no more search (its tree would grow unchecked)
    winners = game.winner.astype(np.int64)
    games = np.concatenate(record["game"])
    order = np.argsort(games, kind="stable")  # game by game, each in move order
    to_play = np.concatenate(record["to_play"])[order]
    z = (winners[games[order]] * to_play).astype(np.float32)
    stones, pi, full, v = (np.concatenate(record[k])[order] for k in ("stones", "pi", "full", "v"))
    if search_value_weight > 0:  # the value target: (1 − λ) z + λ v
        z = ((1 - search_value_weight) * z + search_value_weight * v).astype(np.float32)
    weight = full if full_search_prob < 1 else None  # without playout caps every π is a target
    out = SelfPlayGames(positions(stones, to_play == 1, pi, z, weight), winners, game.move_count.copy(), resigned,
                        [game.sgf(b, *names) for b in range(min(sgf_games, B))])  # a resigned game's RE is B+R/W+R
    if resign:
        played = np.flatnonzero(~may_resign & (winners != 0))
        out.played_out = int((~may_resign).sum())
        w_col = (winners[played] == -1).astype(int)
        mins = lowest[played, w_col]
        out.false_positives = int((mins < resignation.threshold).sum())
        out.winner_min_values = [float(v) for v in mins if np.isfinite(v)]
    return out
