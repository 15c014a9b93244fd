"""Freestyle Gomoku on an N×N board, k in a row (book 14.3: 13×13, 5; overlines win), batched over games.

    g = Gomoku(num_games=64, size=13, win_length=5)
    g.step(actions)                # one point r·N + c per game
    g.legal_mask(), g.to_play, g.done, g.winner, g.observation()

A full board with no line is a draw. Size 3 with k = 3 is tic-tac-toe.
"""

from __future__ import annotations

import numpy as np

from envs.board.base import BatchedBoard

DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))  # the four lines through a point


def line_windows(size: int, k: int) -> np.ndarray:
    """(W, k) point indices of every run of k points in a row, column or diagonal."""
    out = []
    for r in range(size):
        for c in range(size):
            for dr, dc in DIRECTIONS:
                if 0 <= r + (k - 1) * dr < size and 0 <= c + (k - 1) * dc < size:
                    out.append([(r + i * dr) * size + c + i * dc for i in range(k)])
    return np.asarray(out, np.int64).reshape(-1, k)


class Gomoku(BatchedBoard):
    game = "gomoku"

    def __init__(self, num_games: int = 1, size: int = 13, win_length: int = 5):
        if not isinstance(win_length, int) or not 2 <= win_length <= size:
            raise ValueError(f"win_length must be an integer in 2..{size} (the board size), got {win_length!r}")
        self.win_length = win_length
        self.num_actions = size * size
        self.max_moves = size * size
        super().__init__(num_games, size)
        self.windows = line_windows(size, win_length)
        # (N², W, k): the windows through each point, padded with windows of the sentinel point N²
        through = [self.windows[(self.windows == p).any(1)] for p in range(self.num_points)]
        width = max(len(w) for w in through)
        self.point_windows = np.full((self.num_points, width, win_length), self.num_points, np.int64)
        for p, w in enumerate(through):
            self.point_windows[p, : len(w)] = w

    def random_outcome(self, rng: np.random.Generator) -> np.ndarray:
        """The winner (+1, −1, 0) of one uniformly random playout of every game, in one shot: the empty points
        are filled in a random order, alternating colours from the player to move, and the game goes to the side
        whose first k-in-a-row window completes first (the same law as playing random moves one by one)."""
        B, P = self.num_games, self.num_points
        rows = np.arange(B)[:, None]
        empty = self.board == 0
        order = np.argsort(np.where(empty, rng.random((B, P)), 2.0), axis=1)  # the empty points first, shuffled
        when = np.empty_like(order)
        when[rows, order] = np.arange(P)
        colour = np.where(empty, np.where(when % 2 == 0, self.to_play[:, None], -self.to_play[:, None]), self.board)
        completed = np.where(empty, when, -1)[:, self.windows].max(-1)  # (B, W): when each window fills
        first = {}
        for c in (1, -1):
            first[c] = np.where((colour[:, self.windows] == c).all(-1), completed, P + 1).min(-1)
        winner = np.where(first[1] < first[-1], 1, np.where(first[-1] < first[1], -1, 0))
        return np.where(self.done, self.winner, winner).astype(np.int8)

    def result_string(self, game: int = 0) -> str:
        """SGF's RE: "B+" or "W+" (a line was made: no score, no resignation), "0" for a full-board draw."""
        if not self.done[game]:
            return ""
        return {1: "B+", -1: "W+", 0: "0"}[int(self.winner[game])]

    def legal_mask(self) -> np.ndarray:
        """(B, N²) bool: the empty points of games still going on."""
        return (self.board == 0) & ~self.done[:, None]

    def _play(self, games: np.ndarray, actions: np.ndarray) -> None:
        colour = self.to_play[games]
        self.board[games, actions] = colour
        # a win is a full window of k through the new stone: gather the windows of that point (padded with an
        # always-empty sentinel point) and test them all at once
        ext = np.concatenate([self.board[games], np.zeros((len(games), 1), np.int8)], axis=1)
        cells = np.take_along_axis(ext, self.point_windows[actions].reshape(len(games), -1), axis=1)
        won = (cells.reshape(len(games), -1, self.win_length) == colour[:, None, None]).all(-1).any(-1)
        full = (self.move_count[games] + 1) >= self.max_moves
        self.done[games] = won | full
        self.winner[games] = np.where(won, colour, 0)
