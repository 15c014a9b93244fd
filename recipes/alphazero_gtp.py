"""Chapter 14: a GTP v2 engine for Go, searching with MCTS (and a trained network when given one).

    python -m recipes.alphazero_gtp                                   # uniform prior, zero value: search alone
    python -m recipes.alphazero_gtp --checkpoint net.pt --num-simulations 400
    gogui -program "python -m recipes.alphazero_gtp"                  # play it in GoGui
    python -m recipes.gtp_referee --white "gnugo --mode gtp --chinese-rules --capture-all-dead --level 1"   # GNU Go

It reads GTP commands on stdin and writes only GTP responses on stdout (logs go to stderr). Commands:
protocol_version, name, version, known_command, list_commands, boardsize, clear_board, komi, play, genmove, undo,
showboard, final_score, quit. A malformed or illegal command is answered "? reason" and the engine goes on.

genmove runs --num-simulations simulations of the search the network was trained with (--search auto: PUCT,
modules/mcts.py with the book's constants, playing the most visited move; or Gumbel, modules/gumbel.py, playing
Sequential Halving's best). The engine passes when the opponent has just passed and it leads on the area count, or when
nothing else is legal; without a network it never chooses a pass otherwise (a uniform search cannot judge one).
With a network it resigns when the search's value drops below --resign-threshold after move 20.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

from envs.errors import ConfigError
from recipes.common.config import check_int, main


@dataclass
class Config:
    PRESETS: ClassVar = {}

    checkpoint: str = ""
    """a network to search with: a run directory of recipes.alphazero (its checkpoint.pt) or one of its .pt files,
    book:<file> for the book's published .ckpt ({"network": state_dict}), or a bare state_dict; empty: uniform
    prior, value 0"""
    num_simulations: int = 200
    """MCTS simulations per genmove (the book: 200 for Go in self-play, 400 in its play scripts)"""
    board_size: int = 9
    """the board size until a boardsize command changes it"""
    komi: float = 7.5
    """komi until a komi command changes it"""
    ko: Literal["positional", "simple"] = "positional"
    """ko rule: positional superko, or simple (the book's rule: no immediate single-stone retake)"""
    leaves_per_round: int = 8
    """leaves evaluated per network call, kept apart by virtual loss (the book: 8)"""
    resign_threshold: float = -0.9
    """with a network: resign when the root value is below this (−1 never resigns)"""
    pass_after: int = 0
    """search a pass only from this move on unless nothing else is legal (recipes.alphazero's --pass-after); the
    opponent may pass any time"""
    settle: Literal["auto", "on", "off"] = "auto"
    """play games out to a settled board, as recipes.alphazero --settle (its Go CPU preset): never fill an own
    eye, pass only when nothing else is left or when the pass wins right after the opponent's (auto: as the
    --checkpoint run directory's config.json says; off for other checkpoints and without one)"""
    search: Literal["auto", "puct", "gumbel"] = "auto"
    """the search of genmove: puct (the book's) or gumbel (recipes.alphazero --search gumbel); auto: as the
    --checkpoint run directory's config.json says, puct for other checkpoints and without one"""
    seed: int = 0
    """random seed (breaks ties between equally visited moves)"""
    device: str = "cpu"
    """where the network runs: cpu, cuda, or cuda:N"""

    def validate(self) -> None:
        check_int(self, "num_simulations")
        check_int(self, "leaves_per_round")
        check_int(self, "seed", lo=0)
        check_int(self, "pass_after", lo=0)
        if not 2 <= self.board_size <= 25:
            raise ConfigError("board_size", self.board_size, "must be an integer in 2..25")
        if not -1.0 <= self.resign_threshold <= 1.0:
            raise ConfigError("resign_threshold", self.resign_threshold, "must be in [-1, 1]")


def load_network(checkpoint: str, board_size: int, device: str = "cpu"):
    """The AlphaZeroNet of a checkpoint file, ``book:<file>`` or run directory; ConfigError naming --checkpoint."""
    from modules.az_network import read_network

    try:
        return read_network(checkpoint, board_size).to(device)
    except ValueError as e:
        raise ConfigError("checkpoint", checkpoint, str(e)) from None


def trained_with(checkpoint: str, option: str, default):
    """The value of ``option`` (e.g. settle, search) in the config.json of ``checkpoint`` if it is a
    recipes.alphazero run directory; ``default`` for other checkpoints, unreadable configs and runs without it."""
    config = Path(checkpoint) / "config.json" if checkpoint and not checkpoint.startswith("book:") else None
    if config is None or not config.is_file():
        return default
    try:
        return json.loads(config.read_text()).get(option, default)
    except (OSError, ValueError):
        return default


def serve(cfg: Config, stdin=None, stdout=None) -> None:
    """Answers GTP on ``stdin`` until quit or end of input."""
    from modules import mcts
    from modules.gtp import GTPEngine

    cfg.validate()
    evaluate, has_network = mcts.uniform_evaluator, False
    if cfg.checkpoint:
        from modules.az_network import network_evaluator

        evaluate, has_network = network_evaluator(load_network(cfg.checkpoint, cfg.board_size, cfg.device),
                                                  cfg.device), True
    settle = cfg.settle == "on" or (cfg.settle == "auto" and bool(trained_with(cfg.checkpoint, "settle", False)))
    search = trained_with(cfg.checkpoint, "search", "puct") if cfg.search == "auto" else cfg.search
    print(f"alphazero_gtp: {search} search, {cfg.num_simulations} simulations, settle {'on' if settle else 'off'}",
          file=sys.stderr)
    engine = GTPEngine(evaluate, cfg.num_simulations, board_size=cfg.board_size, komi=cfg.komi, ko=cfg.ko,
                       leaves_per_round=cfg.leaves_per_round, has_network=has_network,
                       resign_threshold=cfg.resign_threshold, seed=cfg.seed, pass_after=cfg.pass_after,
                       settle=settle, search=search)
    stdin = sys.stdin if stdin is None else stdin
    stdout = GTP_OUT if stdout is None else stdout
    for line in stdin:
        response = engine.handle(line)
        if response is not None:
            stdout.write(response)
            stdout.flush()
        if engine.quit:
            break


GTP_OUT = sys.stdout  # the real stdout; while serving, anything else printed goes to stderr

if __name__ == "__main__":
    sys.stdout = sys.stderr  # only GTP may reach the controller's pipe
    main(Config, serve, description=__doc__)
