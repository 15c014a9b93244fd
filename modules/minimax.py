"""Perfect play on boards small enough to solve (tic-tac-toe = Gomoku 3×3, k 3): negamax over every reachable
position, memoised, as the oracle AlphaZero's tests play against.

    solver = Minimax(Gomoku(1, 3, 3))
    solver.value(game)             # (B,) +1/0/−1: the outcome under perfect play for the player to move
    act = solver.player()          # a player (modules/players.py) choosing uniformly among the best moves
    solver.every_line(me, rng)     # {"positions", "losing_moves"}: ``me`` against every line of perfect play
"""

from __future__ import annotations

import numpy as np

from envs.board.base import BatchedBoard


class Minimax:
    def __init__(self, template: BatchedBoard, max_positions: int = 2_000_000):
        self.template = template.take([0])
        self.template.reset()
        self.max_positions = max_positions
        self._values: dict[bytes, int] = {}

    def _key(self, game: BatchedBoard, g: int) -> bytes:
        return game.board[g].tobytes() + game.to_play[g : g + 1].tobytes()

    def _solve(self, game: BatchedBoard) -> int:
        """The value of one game (a batch of 1) for its player to move."""
        key = self._key(game, 0)
        if key in self._values:
            return self._values[key]
        if len(self._values) >= self.max_positions:
            raise RuntimeError(f"Minimax: more than {self.max_positions} positions; the board is too big to solve")
        best = -2
        for a in np.flatnonzero(game.legal_mask()[0]):
            child = game.take([0])
            reward = child.step([a], check=False)[0]
            v = int(reward) if child.done[0] else -self._solve(child)
            best = max(best, v)
            if best == 1:
                break
        self._values[key] = best
        return best

    def value(self, game: BatchedBoard) -> np.ndarray:
        """(B,) the perfect-play outcome for the player to move in each game (0 for finished games)."""
        return np.array([0 if game.done[g] else self._solve(game.take([g])) for g in range(game.num_games)])

    def action_values(self, game: BatchedBoard, g: int = 0) -> np.ndarray:
        """(A,) the outcome for the mover after each legal action of game g (−2 for illegal ones)."""
        out = np.full(game.num_actions, -2)
        for a in np.flatnonzero(game.legal_mask()[g]):
            child = game.take([g])
            reward = child.step([a], check=False)[0]
            out[a] = int(reward) if child.done[0] else -self._solve(child)
        return out

    def player(self):
        """A player that always keeps the best outcome, choosing at random among the moves that keep it."""

        def act(game: BatchedBoard, rng: np.random.Generator) -> np.ndarray:
            actions = np.zeros(game.num_games, np.int64)
            for g in np.flatnonzero(~game.done):
                q = self.action_values(game, g)
                actions[g] = rng.choice(np.flatnonzero(q == q.max()))
            return actions

        return act

    def every_line(self, player, rng: np.random.Generator) -> dict:
        """``player`` against perfect play along every line, not a sample of games: from each first move, with either
        colour, and whichever of its best moves perfect play picks. Depth by depth, ``player`` moves in all of its
        positions at once (one batch, as in a match). A position is the board with its history (what a network sees),
        so one board reached in two move orders counts twice. Returns how many positions it moved in and in how many
        its move lowered the position's perfect-play value: each is a game perfect play wins (or fails to lose)."""
        frontier = []
        for first in range(self.template.num_actions):
            game = self.template.take([0])
            game.step([first])
            frontier += [(game, colour) for colour in (1, -1)]
        seen, losing = set(), 0
        while frontier:
            mine, nxt = [], []
            for game, colour in frontier:
                if game.done[0]:
                    continue
                if game.to_play[0] != colour:  # perfect play: every best move is a line
                    q = self.action_values(game)
                    for a in np.flatnonzero(q == q.max()):
                        child = game.take([0])
                        child.step([a], check=False)
                        nxt.append((child, colour))
                elif (key := game.history[0].tobytes() + game.to_play[:1].tobytes()) not in seen:
                    seen.add(key)
                    mine.append(game)
            if mine:
                batch = self.template.take(np.zeros(len(mine), np.int64))
                for i, game in enumerate(mine):
                    batch.put([i], game)
                actions = player(batch, rng)
                for game, a in zip(mine, actions):
                    q = self.action_values(game)
                    losing += int(q[a] < q.max())
                    child = game.take([0])
                    child.step([a])
                    nxt.append((child, int(game.to_play[0])))
            frontier = nxt
        return {"positions": len(seen), "losing_moves": losing}

    def reachable(self) -> BatchedBoard:
        """Every position reachable from the empty board where the game is not over, as one batch."""
        seen, frontier, found = set(), [self.template], []
        while frontier:
            game = frontier.pop()
            for a in np.flatnonzero(game.legal_mask()[0]):
                child = game.take([0])
                child.step([a], check=False)
                key = self._key(child, 0)
                if child.done[0] or key in seen:
                    continue
                seen.add(key)
                found.append(child)
                frontier.append(child)
        batch = self.template.take(np.zeros(len(found) + 1, np.int64))
        for i, game in enumerate([self.template] + found):
            batch.put([i], game)
        return batch
