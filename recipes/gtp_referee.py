"""Chapter 14: a referee that plays two GTP engines against each other under our rules, and writes SGF.

    python -m recipes.gtp_referee                                   # ours (search alone) vs GNU Go level 1
    python -m recipes.gtp_referee --games 10 --alternate --black "python -m recipes.alphazero_gtp --checkpoint net.pt"
    python -m recipes.gtp_referee --white "gnugo --mode gtp --chinese-rules --capture-all-dead --level 10 --positional-superko"

Each move an engine generates is checked against our rules (envs/board/go.py: positional superko by default,
suicide illegal) before the other engine is told it; an illegal or unreadable move loses the game on the spot
(result "B+F"/"W+F", the offending move named). Games end at two passes, a resignation, or --max-moves, and are
scored by Tromp-Taylor area counting with --komi; each engine's own final_score is recorded beside it, and a game
whose winner an engine disputes is flagged (GNU Go judges dead stones where Tromp-Taylor counts the board as it
stands: run it with --capture-all-dead, as below, so that it clears dead stones before it passes).
Every game's SGF and a summary.json go to --out-dir. GNU Go comes from Debian's ``gnugo`` package (scripts/setup.sh
installs it when run as root); it lives in /usr/games, which need not be on PATH.
"""  # noqa: E501 (the GNU Go command line above, kept whole to be copied)

from __future__ import annotations

import json
import shlex
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

from envs.errors import ConfigError
from recipes.common.config import check_int, main

OURS = "python -m recipes.alphazero_gtp --num-simulations 64"
GNUGO = "gnugo --mode gtp --chinese-rules --capture-all-dead --level 1 --positional-superko"


@dataclass
class Config:
    PRESETS: ClassVar = {}

    black: str = OURS
    """the black engine's command line ("python" means this interpreter; "gnugo" is found in /usr/games too)"""
    white: str = GNUGO
    """the white engine's command line"""
    games: int = 1
    """games to play"""
    alternate: bool = False
    """swap colours after every game"""
    board_size: int = 9
    """board size"""
    komi: float = 7.5
    """komi, given to both engines and used in the count"""
    ko: Literal["positional", "simple"] = "positional"
    """the ko rule the referee enforces"""
    max_moves: int = 0
    """moves after which a game is counted as it stands (0: 3·N², enough for any sane game)"""
    out_dir: str = ""
    """where the SGF files and summary.json go (default runs/gtp_referee/<timestamp>)"""
    quiet: bool = False
    """print nothing but errors"""

    def validate(self) -> None:
        check_int(self, "games")
        check_int(self, "max_moves", lo=0)
        if not 2 <= self.board_size <= 25:
            raise ConfigError("board_size", self.board_size, "must be an integer in 2..25")
        for side in ("black", "white"):
            command = engine_command(getattr(self, side))
            if not command or shutil.which(command[0]) is None:
                raise ConfigError(side, getattr(self, side), f"no such program {command[:1]}"
                                  + (" (install GNU Go: apt-get install -y gnugo)" if "gnugo" in command[:1] else ""))


def engine_command(text: str) -> list[str]:
    words = shlex.split(text)
    if words and words[0] == "python":
        words[0] = sys.executable
    if words and words[0] == "gnugo":
        from modules.gtp import gnugo_path

        words[0] = gnugo_path() or "gnugo"
    return words


def referee(cfg: Config) -> dict:
    from modules.gtp import GTPClient, GTPError, play_game

    cfg.validate()
    out = Path(cfg.out_dir or f"runs/gtp_referee/{time.strftime('%Y%m%d-%H%M%S')}")
    out.mkdir(parents=True, exist_ok=True)
    max_moves = cfg.max_moves or 3 * cfg.board_size ** 2
    engines = [(cfg.black, "black"), (cfg.white, "white")]
    records, wins = [], {"black engine": 0, "white engine": 0, "draw or void": 0}
    for i in range(cfg.games):
        order = engines if not (cfg.alternate and i % 2) else engines[::-1]
        clients = []
        try:
            for text, side in order:
                clients.append(GTPClient(engine_command(text), name=f"{side}:{shlex.split(text)[0]}"))
                clients[-1].name = clients[-1].send("name") or clients[-1].name
            record = play_game(*clients, cfg.board_size, cfg.komi, cfg.ko, max_moves)
        except GTPError as e:
            raise ConfigError("black" if not clients or len(clients) == 1 else "white", "engine", str(e)) from None
        finally:
            for c in clients:
                c.close()
        record.update(game=i + 1, black=order[0][1] + " engine", white=order[1][1] + " engine")
        sgf_path = out / f"game_{i + 1:03d}.sgf"
        sgf_path.write_text(record.pop("sgf"))
        record["sgf_file"] = str(sgf_path)
        winner = {"B": record["black"], "W": record["white"]}.get(record["result"][0], "draw or void")
        wins[winner] += 1
        records.append(record)
        if not cfg.quiet:
            print(f"game {i + 1}: {record['black']} as black, {record['white']} as white: {record['result']} "
                  f"({record['reason']}, {record['moves']} moves) -> {sgf_path}")
    summary = {"games": records, "wins": wins, "black": cfg.black, "white": cfg.white, "komi": cfg.komi,
               "board_size": cfg.board_size, "ko": cfg.ko}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if not cfg.quiet:
        print(f"wins: {wins}; summary: {out / 'summary.json'}")
    return summary


if __name__ == "__main__":
    main(Config, referee, description=__doc__)
