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

    def legal_mask(self) -> np.ndarray:
        """(B, N²) bool: the empty points of games still going on."""
        return (self.board == 0) & ~self.done[:, None]

    def _play(self, games: np.ndarray, actions: np.ndarray) -> None:
        N, k = self.size, self.win_length
        colour = self.to_play[games]
        self.board[games, actions] = colour
        r, c = np.divmod(actions, N)
        won = np.zeros(len(games), bool)
        for dr, dc in DIRECTIONS:
            length = np.ones(len(games), np.int32)
            for sign in (1, -1):  # walk both ways from the new stone while the stones are ours
                going = np.ones(len(games), bool)
                for s in range(1, k):
                    rr, cc = r + sign * s * dr, c + sign * s * dc
                    inside = (rr >= 0) & (rr < N) & (cc >= 0) & (cc < N)
                    point = np.where(inside, rr * N + cc, 0)
                    going &= inside & (self.board[games, point] == colour)
                    length += going
            won |= length >= k  # ≥ k: overlines win (freestyle)
        full = (self.move_count[games] + 1) >= self.max_moves
        self.done[games] = won | full
        self.winner[games] = np.where(won, colour, 0)
