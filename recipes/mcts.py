"""Chapter 14.2: Monte Carlo tree search with random rollouts, played against a uniformly random player.

    python -m recipes.mcts --env gomoku --board-size 9             # Gomoku 9×9, five in a row
    python -m recipes.mcts --env gomoku --board-size 3 --win-length 3 --games 100   # tic-tac-toe
    python -m recipes.mcts --opponent mcts                         # the search against itself

Each move the search runs --num-simulations simulations from the current position (modules/mcts.py):
    select   a* = argmax_a Q(s,a) + c √(ln N(s) / N(s,a)) (UCT), down to an action not tried yet (each move of a
             node is tried once before any is tried twice)
    expand   play a* (one game step) and add the new node, P uniform over its legal moves
    evaluate v = the outcome of --num-rollouts random games played out from it, for the player to move there
    backup   N(s,a) += 1, W(s,a) += ±v along the path, the sign flipping at every level
and plays the most visited move. Half the games the search plays black, half white; all games run at once, so
the leaves of every game are rolled out together. Prints the win/draw/loss rates of the search and writes them
to summary.json.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from envs.errors import ConfigError
from recipes.common.config import RunConfig, check_int, main
from recipes.common.run import Run


@dataclass
class Config(RunConfig):
    PRESETS: ClassVar = {}

    env: Literal["gomoku", "go"] = "gomoku"
    """the game: gomoku (k in a row) or go (area scoring, komi 7.5)"""
    board_size: int = 9
    """board size N"""
    win_length: int = 5
    """Gomoku: stones in a row that win (3 on a 3×3 board is tic-tac-toe)"""
    games: int = 20
    """games to play: half with the search as black, half as white"""
    num_simulations: int = 400
    """simulations per move"""
    num_rollouts: int = 1
    """random games played out per evaluated leaf (their mean outcome is its value)"""
    leaves_per_round: int = 8
    """leaves per game selected (apart, by virtual loss) before one batched rollout"""
    opponent: Literal["random", "mcts"] = "random"
    """the other player: uniformly random legal moves, or the same search"""
    c_uct: float = 1.0
    """exploration constant c of the UCT rule (values are in [−1, 1])"""

    def env_family(self) -> str:
        return self.env

    def validate(self) -> None:
        super().validate()
        for name in ("games", "num_simulations", "num_rollouts", "leaves_per_round"):
            check_int(self, name)
        if not self.c_uct >= 0:
            raise ConfigError("c_uct", self.c_uct, "must be >= 0")
        if not 2 <= self.board_size <= 19:
            raise ConfigError("board_size", self.board_size, "must be an integer in 2..19")
        if self.env == "gomoku" and not 2 <= self.win_length <= self.board_size:
            raise ConfigError("win_length", self.win_length, f"must be in 2..{self.board_size} (the board size)")


def train(cfg: Config) -> dict:
    from envs.board import make_game
    from modules import mcts
    from modules.players import mcts_player, play_match, random_player

    cfg.validate()
    rng = np.random.default_rng(cfg.seed)
    rules = {"win_length": cfg.win_length} if cfg.env == "gomoku" else {}
    search = mcts_player(mcts.rollout_evaluator(rng, cfg.num_rollouts), cfg.num_simulations,
                         leaves_per_round=cfg.leaves_per_round, select=mcts.ucb1(cfg.c_uct))
    other = random_player if cfg.opponent == "random" else search
    name = f"{cfg.env} {cfg.board_size}x{cfg.board_size}" + (f", {cfg.win_length} in a row" if rules else "")
    with Run("mcts", cfg, env=name) as run:
        results = {}
        for colour, label in ((1, "black"), (-1, "white")):
            n = cfg.games // 2 + (cfg.games % 2 if colour == 1 else 0)
            if n == 0:
                continue
            game = make_game(cfg.env, n, cfg.board_size, **rules)
            with run.progress(game.max_moves, f"search as {label}", "moves") as bar:
                black, white = (search, other) if colour == 1 else (other, search)
                winners = play_match(game, black, white, rng, progress=lambda g: bar.update(1))
            results[label] = {"wins": int((winners == colour).sum()), "draws": int((winners == 0).sum()),
                              "losses": int((winners == -colour).sum()), "games": n}
        total = {k: sum(r[k] for r in results.values()) for k in ("wins", "draws", "losses", "games")}
        rates = {f"{k[:-1] if k != 'losses' else 'loss'}_rate": total[k] / total["games"]
                 for k in ("wins", "draws", "losses")}
        run.print(f"MCTS ({cfg.num_simulations} simulations, {cfg.num_rollouts} rollout(s) per leaf) vs "
                  f"{cfg.opponent} on {name}, {total['games']} games:")
        for label, r in results.items():
            run.print(f"  as {label}: {r['wins']} won, {r['draws']} drawn, {r['losses']} lost")
        run.print(f"  win rate {rates['win_rate']:.2f}, draw rate {rates['draw_rate']:.2f}, "
                  f"loss rate {rates['loss_rate']:.2f}")
        run.log(rates, step=total["games"])
        return run.finish(**rates, **{f"as_{k}": v for k, v in results.items()}, opponent=cfg.opponent,
                          num_simulations=cfg.num_simulations)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
