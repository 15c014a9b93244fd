"""What Go and Gomoku share: a batch of games held as arrays whose first dimension is the game.

Every field of a game is one numpy array with a leading batch dimension, so a search can gather the states of many
leaves (``take``), write them back into a pool (``put``) and step them all with one call. Colours: BLACK = 1,
WHITE = −1, EMPTY = 0; black moves first. An action is a point index r·N + c (Go adds pass, N²).
"""

from __future__ import annotations

import copy

import numpy as np

BLACK, WHITE, EMPTY = 1, -1, 0
HISTORY = 8  # board positions in the observation: 8 × [own, opponent] + the to-play plane = 17 planes
COLUMNS = "ABCDEFGHJKLMNOPQRSTUVWXYZ"  # GTP/GoGui column letters: no I
SGF_LETTERS = "abcdefghijklmnopqrstuvwxyz"


class BatchedBoard:
    """The fields and methods both games share; a game adds its rules (``legal_mask``, ``_play``)."""

    game = ""  # "go" or "gomoku"
    FIELDS = ("board", "history", "to_play", "move_count", "done", "winner", "moves")

    def __init__(self, num_games: int = 1, size: int = 9):
        if not isinstance(size, int) or size < 2 or size > 25:
            raise ValueError(f"board size must be an integer in 2..25, got {size!r}")
        if not isinstance(num_games, int) or num_games < 1:
            raise ValueError(f"num_games must be a positive integer, got {num_games!r}")
        self.size, self.num_games = size, num_games
        self.num_points = size * size
        self.reset()

    # --- state ------------------------------------------------------------------------------------------------
    def reset(self) -> "BatchedBoard":
        B, N = self.num_games, self.size
        self.board = np.zeros((B, N * N), np.int8)  # flat: point r·N + c
        self.history = np.zeros((B, HISTORY, N * N), np.int8)  # history[:, 0] is the current board
        self.to_play = np.full(B, BLACK, np.int8)
        self.move_count = np.zeros(B, np.int32)
        self.done = np.zeros(B, bool)
        self.winner = np.zeros(B, np.int8)  # BLACK, WHITE, or 0 (draw, or not over)
        self.moves = np.full((B, self.max_moves), -1, np.int16)  # the game record, for SGF
        return self

    def take(self, idx) -> "BatchedBoard":
        """A new batch holding copies of games ``idx`` (an index array or a boolean mask)."""
        out = copy.copy(self)
        for name in self.FIELDS:
            setattr(out, name, getattr(self, name)[idx].copy())
        out.num_games = len(out.to_play)
        return out

    def put(self, idx, other: "BatchedBoard") -> None:
        """Writes the games of ``other`` into positions ``idx`` of this batch."""
        for name in self.FIELDS:
            getattr(self, name)[idx] = getattr(other, name)

    # --- stepping ---------------------------------------------------------------------------------------------
    def step(self, actions, where=None, check: bool = True) -> np.ndarray:
        """Plays ``actions[g]`` in every game g (or only where ``where`` is True); returns the reward of the player
        who moved: +1 if that move won the game, −1 if it lost it, 0 otherwise (a draw, or the game goes on)."""
        actions = np.asarray(actions, np.int64).reshape(-1)
        if len(actions) != self.num_games:
            raise ValueError(f"need one action per game ({self.num_games}), got {len(actions)}")
        games = np.arange(self.num_games) if where is None else np.flatnonzero(where)
        if check:
            if self.done[games].any():
                raise ValueError(f"game {int(games[self.done[games]][0])} is over")
            bad = (actions[games] < 0) | (actions[games] >= self.num_actions)
            if not bad.any():
                bad = ~self.legal_mask()[games, actions[games]]
            if bad.any():
                g = int(games[bad][0])
                raise ValueError(f"illegal move {self.action_to_gtp(int(actions[g]))} in game {g}")
        reward = np.zeros(self.num_games, np.float32)
        if len(games) == 0:
            return reward
        mover = self.to_play[games].copy()
        sub = games if where is not None else slice(None)
        self.moves[games, self.move_count[games]] = actions[games]
        self._play(games, actions[games])
        self.history[sub] = np.roll(self.history[sub], 1, axis=1)
        self.history[games, 0] = self.board[games]
        self.move_count[games] += 1
        self.to_play[games] = -mover
        over = self.done[games]
        reward[games] = np.where(over, (self.winner[games] * mover).astype(np.float32), 0.0)
        return reward

    def random_actions(self, rng: np.random.Generator) -> np.ndarray:
        """(B,) a uniformly random legal move per game (Go passes only when nothing else is legal)."""
        legal = self.legal_mask()
        if self.num_actions > self.num_points:  # the last action is pass
            legal[:, -1] &= ~legal[:, :-1].any(-1)
        return np.where(legal, rng.random(legal.shape), -1.0).argmax(-1)

    def resign(self, games) -> None:
        """The player to move in ``games`` resigns."""
        games = np.atleast_1d(np.asarray(games))
        self.winner[games] = -self.to_play[games]
        self.done[games] = True

    # --- views ------------------------------------------------------------------------------------------------
    def observation(self) -> np.ndarray:
        """(B, 17, N, N) float32 from the view of the player to move: [own_t, opp_t, own_t−1, opp_t−1, …, own_t−7,
        opp_t−7, to-play plane (1 if black moves)], as the book's network reads."""
        B, N = self.num_games, self.size
        c = self.to_play[:, None, None]
        own, opp = self.history == c, self.history == -c
        planes = np.stack([own, opp], axis=2).reshape(B, 2 * HISTORY, N, N)
        to_play = np.broadcast_to((self.to_play == BLACK)[:, None, None, None], (B, 1, N, N))
        return np.concatenate([planes, to_play], axis=1).astype(np.float32)

    def action_to_gtp(self, action: int) -> str:
        """A point as GTP writes it (column letter without I, row number from the bottom): 0 → 'A9' on 9×9."""
        if action == self.num_points:
            return "pass"
        if not 0 <= action < self.num_points:
            return str(action)
        r, c = divmod(int(action), self.size)
        return f"{COLUMNS[c]}{self.size - r}"

    def gtp_to_action(self, vertex: str) -> int:
        """The inverse of ``action_to_gtp``; raises ValueError on a vertex off this board."""
        v = vertex.strip().upper()
        if v == "PASS" and self.num_actions > self.num_points:
            return self.num_points
        if len(v) < 2 or v[0] not in COLUMNS[: self.size] or not v[1:].isdigit():
            raise ValueError(f"invalid vertex {vertex!r} for a {self.size}x{self.size} board")
        row = int(v[1:])
        if not 1 <= row <= self.size:
            raise ValueError(f"invalid vertex {vertex!r} for a {self.size}x{self.size} board")
        return (self.size - row) * self.size + COLUMNS.index(v[0])

    def render(self, game: int = 0) -> str:
        """The board as text, row 1 at the bottom, with GTP coordinates."""
        N = self.size
        marks = {BLACK: "X", WHITE: "O", EMPTY: "."}
        b = self.board[game].reshape(N, N)
        lines = ["   " + " ".join(COLUMNS[:N])]
        for r in range(N):
            lines.append(f"{N - r:2d} " + " ".join(marks[int(v)] for v in b[r]) + f" {N - r:d}")
        lines.append(lines[0])
        return "\n".join(lines)

    def sgf(self, game: int = 0, black: str = "Black", white: str = "White", result: str | None = None) -> str:
        """The game record of one game as SGF (FF[4]); ``result`` overrides the computed RE[] (e.g. 'W+R')."""
        N = self.size
        if result is None:
            result = self.result_string(game)
        head = f"(;FF[4]GM[1]SZ[{N}]PB[{black}]PW[{white}]{self._sgf_rules()}" + (f"RE[{result}]" if result else "")
        body = []
        for i, a in enumerate(self.moves[game, : self.move_count[game]]):
            colour = "B" if i % 2 == 0 else "W"
            if a == self.num_points:
                body.append(f";{colour}[]")
            else:
                r, c = divmod(int(a), N)
                body.append(f";{colour}[{SGF_LETTERS[c]}{SGF_LETTERS[r]}]")
        return head + "".join(body) + ")\n"

    def result_string(self, game: int = 0) -> str:
        if not self.done[game]:
            return ""
        return {BLACK: "B+", WHITE: "W+", 0: "0"}[int(self.winner[game])] + ("" if self.winner[game] == 0 else "R")

    def _sgf_rules(self) -> str:
        return ""
