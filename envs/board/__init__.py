"""Board games of chapter 14: Go and Gomoku, batched over games (``take``/``put``/``step`` on arrays)."""

from envs.board.base import BLACK, EMPTY, WHITE, BatchedBoard
from envs.board.go import Go
from envs.board.gomoku import Gomoku

GAMES = ("go", "gomoku")


def make_game(game: str, num_games: int = 1, size: int | None = None, **rules) -> BatchedBoard:
    """``make_game("go", 64, 9, komi=7.5, ko="simple")`` or ``make_game("gomoku", 64, 13, win_length=5)``."""
    if game == "go":
        return Go(num_games, 9 if size is None else size, **rules)
    if game == "gomoku":
        return Gomoku(num_games, 13 if size is None else size, **rules)
    raise ValueError(f"unknown game {game!r}; choose one of {', '.join(GAMES)}")


__all__ = ["BLACK", "WHITE", "EMPTY", "BatchedBoard", "Go", "Gomoku", "GAMES", "make_game"]
