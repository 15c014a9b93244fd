"""A ladder of pure MCTS players with fixed Elo ratings: yardsticks for Gomoku networks that do not drift.

Rung p is plain MCTS (14.2) with p random-rollout playouts per move: UCB1 with c = 1, the evaluation's leaves per
round, τ 1 for the evaluation's opening moves, then the most visited move; every game of a match is searched at
once. The rungs' ratings are measured once per board (``calibrate``): each rung plays the next one and the one after
it, colours alternating, and a Bradley-Terry fit (modules/rating.py) with MCTS at 1,000 playouts held at 0 rates the
others, so a rating on this scale reads "Elo points above pure MCTS-1000". ``Ladder`` plays a network against every
rung in each evaluation and rates it by a fit over every game it has recorded, the rungs fixed: the networks are the
free players, linked by their games against each other.

The package ships calibrations (mcts_ladder.json next to this file, written by benchmarks/mcts_ladder.py) for the
boards listed there. The search settings they were measured with are part of each entry: a run whose rungs search
otherwise, or a board without an entry, is calibrated at its first evaluation.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np

from modules import mcts
from modules.players import match_scores, mcts_player
from modules.rating import fit_elo, tally

RUNGS = (250, 500, 1000, 2000, 4000)
ANCHOR = 1000  # the playouts of the rung rated 0
UCB_C = 1.0  # the evaluation's plain MCTS
SHIPPED = Path(__file__).with_name("mcts_ladder.json")
CALIBRATION_GAMES = 100  # per pair of rungs when a run calibrates its own board


def rung_name(playouts: int) -> str:
    return f"mcts{playouts}"


def board_name(size: int, win_length: int) -> str:
    return f"gomoku {size}x{size} k{win_length}"


def settings(leaves_per_round: int, opening_moves: int) -> dict:
    """What a rung's search depends on besides its playouts: a calibration holds for these only."""
    return {"ucb_c": UCB_C, "leaves_per_round": int(leaves_per_round), "opening_moves": int(opening_moves)}


def rung_player(playouts: int, rng: np.random.Generator, *, leaves_per_round: int = 8, opening_moves: int = 2):
    """Pure MCTS with ``playouts`` random-rollout simulations per move."""
    return mcts_player(mcts.rollout_evaluator(rng), playouts, select=mcts.ucb1(UCB_C),
                       leaves_per_round=leaves_per_round, opening_moves=opening_moves)


def calibration_pairs(rungs) -> list[tuple[int, int]]:
    """Each rung against the next and the one after it (MCTS-1000 among them, the anchor): the chain of
    neighbours links every rung to the anchor, the pairs two apart check it."""
    ladder = sorted({*map(int, rungs), ANCHOR})
    return [(ladder[k], ladder[k + d]) for d in (1, 2) for k in range(len(ladder) - d)]


def calibrate(new_game, rungs, games: int, rng: np.random.Generator, *, leaves_per_round: int = 8,
              opening_moves: int = 2, log=None) -> dict:
    """The ratings of ``rungs`` (MCTS-1000 at 0) from ``games`` games per pair of ``calibration_pairs``;
    ``new_game(n)`` makes a batch of n games of the board. Returns the entry a calibration file holds."""
    record, t0 = [], time.perf_counter()
    pairs = calibration_pairs(rungs)
    for k, (weak, strong) in enumerate(pairs):
        t = time.perf_counter()
        scores = match_scores(new_game, rung_player(strong, rng, leaves_per_round=leaves_per_round,
                                                    opening_moves=opening_moves),
                              rung_player(weak, rng, leaves_per_round=leaves_per_round, opening_moves=opening_moves),
                              games, rng)
        record.append(tally(rung_name(strong), rung_name(weak), scores))
        if log is not None:
            log(f"  ladder calibration {k + 1}/{len(pairs)}: MCTS-{strong} scored {scores.mean():.2f} against "
                f"MCTS-{weak} in {games} games ({time.perf_counter() - t:.0f} s)")
    fit = fit_elo(record, {rung_name(ANCHOR): 0.0})
    playouts = sorted({*map(int, rungs), ANCHOR})
    return {"settings": settings(leaves_per_round, opening_moves), "games_per_pair": int(games),
            "ratings": {str(p): round(fit.ratings[rung_name(p)], 1) for p in playouts},
            "se": {str(p): round(fit.se[rung_name(p)], 1) for p in playouts},
            "record": [list(r) for r in record], "seconds": round(time.perf_counter() - t0, 1)}


def read_calibrations(path: Path = SHIPPED) -> dict:
    """{board name: entry} of a calibration file (none: {})."""
    return json.loads(Path(path).read_text())["boards"] if Path(path).is_file() else {}


def shipped_calibration(board: str, rungs, leaves_per_round: int, opening_moves: int, path: Path = SHIPPED):
    """The shipped entry of ``board`` if it rates every rung under these search settings, else None."""
    entry = read_calibrations(path).get(board)
    if entry is None or entry["settings"] != settings(leaves_per_round, opening_moves):
        return None
    return entry if all(str(p) in entry["ratings"] for p in rungs) else None


def write_calibration(path: Path, board: str, entry: dict) -> None:
    """Adds or replaces ``board``'s entry of the calibration file at ``path`` (the others kept)."""
    path = Path(path)
    boards = read_calibrations(path)
    boards[board] = entry
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"boards": dict(sorted(boards.items()))}, indent=2, ensure_ascii=False)
    # a list of numbers and strings on one line: a record row reads as (player, opponent, wins, draws, losses)
    text = re.sub(r"\[\s+([^\[\]{}]*?)\s+\]", lambda m: "[" + re.sub(r",\s+", ", ", m.group(1)) + "]", text)
    path.write_text(text + "\n")


class Ladder:
    """The rungs of one board, their fixed ratings, and every evaluation game of the networks rated on them.

    ``evaluate(me, vs_previous)`` rates one more network: its games against the previous one (the book's Elo
    games, scores from its side) join the record, it plays ``games`` games against each rung, and its anchored
    Elo is the fit over the whole record. The networks are named net0 (θ₀, the first previous network), net1, ...
    """

    def __init__(self, new_game, board: str, rungs, games: int, rng: np.random.Generator, *,
                 leaves_per_round: int = 8, opening_moves: int = 2, calibration_games: int = CALIBRATION_GAMES,
                 log=None):
        self.new_game, self.board, self.rungs, self.games, self.rng = new_game, board, tuple(rungs), games, rng
        self.leaves_per_round, self.opening_moves = leaves_per_round, opening_moves
        self.calibration_games, self.log = calibration_games, log
        self.calibration: dict | None = None  # the entry the rungs' ratings come from
        self.source = ""  # "shipped" or "measured" (in this run)
        self.record: list[list] = []  # rows (player, opponent, wins, draws, losses)
        self.networks = 0  # networks rated so far (the next one is net<networks + 1>)

    def fixed(self) -> dict[str, float]:
        return {rung_name(p): float(r) for p, r in self.calibration["ratings"].items()}

    def calibrated(self, run_dir: Path | None = None) -> dict:
        """The calibration: kept, shipped, or measured now (and written to ``run_dir``/mcts_ladder.json)."""
        if self.calibration is not None and not all(str(p) in self.calibration["ratings"] for p in self.rungs):
            self.calibration = None  # other rungs than the kept calibration rates (--ladder changed on resume)
        if self.calibration is None:
            self.calibration = shipped_calibration(self.board, self.rungs, self.leaves_per_round, self.opening_moves)
            self.source = "shipped"
        if self.calibration is None:
            pairs = calibration_pairs(self.rungs)
            if self.log is not None:
                self.log(f"no calibration of the MCTS ladder for {self.board} with these search settings: measuring "
                         f"it ({len(pairs)} pairs of rungs, {self.calibration_games} games each)")
            self.calibration = calibrate(self.new_game, self.rungs, self.calibration_games, self.rng,
                                         leaves_per_round=self.leaves_per_round, opening_moves=self.opening_moves,
                                         log=self.log)
            self.source = "measured"
            if run_dir is not None:
                write_calibration(Path(run_dir) / "mcts_ladder.json", self.board, self.calibration)
            if self.log is not None:
                self.log("  ladder ratings: " + ", ".join(f"MCTS-{p} {r:+.0f}"
                                                          for p, r in self.calibration["ratings"].items()))
        return self.calibration

    def evaluate(self, me, vs_previous, run_dir: Path | None = None) -> dict:
        """win_rate_vs_mcts<p> for every rung and the anchored Elo (with its standard error) of ``me``."""
        self.calibrated(run_dir)
        name, previous = f"net{self.networks + 1}", f"net{self.networks}"
        self.record.append(list(tally(name, previous, vs_previous)))
        out = {}
        for p in self.rungs:
            rung = rung_player(p, self.rng, leaves_per_round=self.leaves_per_round, opening_moves=self.opening_moves)
            scores = match_scores(self.new_game, me, rung, self.games, self.rng)
            self.record.append(list(tally(name, rung_name(p), scores)))
            out[f"win_rate_vs_{rung_name(p)}"] = float((scores == 1).mean())
        self.networks += 1
        fit = fit_elo(self.record, self.fixed())
        out["anchored_elo"], out["anchored_elo_se"] = fit.ratings[name], fit.se[name]
        return out

    def state_dict(self) -> dict:
        return {"calibration": self.calibration, "source": self.source, "record": [list(r) for r in self.record],
                "networks": self.networks}

    def load_state_dict(self, state: dict) -> None:
        self.calibration, self.source = state["calibration"], state["source"]
        self.record, self.networks = [list(r) for r in state["record"]], state["networks"]
