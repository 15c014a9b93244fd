"""Go on an N×N board (book 14.4: 9×9, komi 7.5), batched over games, with Tromp-Taylor area scoring.

    g = Go(num_games=64, size=9, komi=7.5, ko="positional")   # ko="simple": the book's rule
    g.step(actions)                # r·N + c, or N² to pass
    g.legal_mask(), g.to_play, g.done, g.winner, g.score(), g.observation()

Rules: captures; suicide is illegal; ko by positional superko (no move may recreate an earlier board position) or,
with ``ko="simple"``, the basic ko rule only (no immediate recapture of a single stone), as the book's code; two
passes in a row, or N²·2 moves, end the game, scored by area (stones + empty regions reaching only one colour, no
dead-stone removal) with komi to white. Resigning is ``resign(games)``.

Everything is array code over the batch: groups are labelled by min-label propagation with pointer jumping,
liberties counted per label, and board positions are Zobrist hashes (one 64-bit key per point and colour).
"""

from __future__ import annotations

import numpy as np

from envs.board.base import BLACK, BatchedBoard

KO_RULES = ("positional", "simple")
OFF = 2  # the colour of the off-board sentinel point


ORTHOGONAL = ((-1, 0), (1, 0), (0, -1), (0, 1))
DIAGONAL = ((-1, -1), (-1, 1), (1, -1), (1, 1))


def neighbour_table(size: int, offsets=ORTHOGONAL) -> np.ndarray:
    """(N², 4) indices of each point's neighbours at ``offsets`` (default: the 4 orthogonal ones; DIAGONAL for the
    diagonals); off-board neighbours point at the sentinel index N²."""
    P = size * size
    nbr = np.full((P, len(offsets)), P, np.int64)
    for p in range(P):
        r, c = divmod(p, size)
        for i, (dr, dc) in enumerate(offsets):
            if 0 <= r + dr < size and 0 <= c + dc < size:
                nbr[p, i] = (r + dr) * size + c + dc
    return nbr


def score_string(score: float) -> str:
    """An area score as SGF and GTP write it: 'B+3.5', 'W+0.5', or '0'."""
    return "0" if score == 0 else f"{'B' if score > 0 else 'W'}+{abs(score):g}"


class Go(BatchedBoard):
    game = "go"
    FIELDS = BatchedBoard.FIELDS + ("ko", "passes", "hashes", "hash", "captured", "label")

    def __init__(self, num_games: int = 1, size: int = 9, komi: float = 7.5, ko: str = "positional",
                 max_moves: int | None = None):
        if ko not in KO_RULES:
            raise ValueError(f"ko must be one of {', '.join(KO_RULES)}; got {ko!r}")
        self.komi, self.ko_rule = float(komi), ko
        self.num_actions = size * size + 1
        self.pass_action = size * size
        self.max_moves = 2 * size * size if max_moves is None else int(max_moves)  # the book's limit: N²·2
        self.nbr = neighbour_table(size)
        self.nbr32 = self.nbr.astype(np.int32)
        self.diag = neighbour_table(size, DIAGONAL)
        rng = np.random.default_rng(20231)  # fixed: the same position has the same hash in every process
        self.zobrist = rng.integers(1, 2**63, size=(3, size * size), dtype=np.int64).view(np.uint64)  # [colour]
        super().__init__(num_games, size)

    def reset(self) -> "Go":
        super().reset()
        B = self.num_games
        self.ko = np.full(B, -1, np.int64)  # the point a simple-ko recapture may not take, or −1
        self.passes = np.zeros(B, np.int8)  # consecutive passes
        self.hash = np.zeros(B, np.uint64)  # Zobrist hash of the current board (0: empty)
        self.hashes = np.zeros((B, self.max_moves + 1), np.uint64)  # every board so far (unused entries 0)
        self.captured = np.zeros(B, bool)  # a capture has happened: before one, no move can repeat a position
        # each stone's group label: the smallest point index in its group (N² off stones), kept up to date by _play
        self.label = np.full((B, self.num_points + 1), self.num_points, np.int16)
        return self

    # --- groups and liberties ---------------------------------------------------------------------------------
    def _extended(self, board: np.ndarray) -> np.ndarray:
        return np.concatenate([board, np.full((len(board), 1), OFF, np.int8)], axis=1)

    def label_groups(self, board: np.ndarray) -> np.ndarray:
        """(B, N²+1) group labels computed from scratch (min-label propagation with pointer jumping); ``_play``
        keeps ``self.label`` equal to this incrementally (tested)."""
        B, P = board.shape
        ext = self._extended(board)
        stone = (ext == 1) | (ext == -1)
        same = (ext[:, self.nbr] == board[:, :, None]) & stone[:, :P, None]
        label = np.where(stone, np.arange(P + 1, dtype=np.int32), np.int32(P))
        base = (np.arange(B, dtype=np.int32) * (P + 1))[:, None]
        nbr_flat = [base + self.nbr[:, d].astype(np.int32) for d in range(4)]  # flat indices into label.ravel()
        sentinel = np.full((B, 1), P, np.int32)
        while True:  # label[label[p]] ≤ label[p] and in the same group, so jumping is safe
            flat = label.ravel()
            new = label[:, :P].copy()
            for d in range(4):
                np.minimum(new, np.where(same[:, :, d], np.take(flat, nbr_flat[d]), P), out=new)
            new = np.concatenate([new, sentinel], axis=1)
            new = np.take(new.ravel(), base + new)
            if np.array_equal(new, label):
                return label
            label = new

    def groups(self, games=None):
        """Groups and liberties of ``games`` (default all). Returns (ext, label, libs_at): ext (G, N²+1) the board
        with the off-board sentinel, label (G, N²+1) each stone's group label (N² elsewhere), libs_at (G, N²+1)
        the liberty count of the group each stone belongs to (0 elsewhere)."""
        board = self.board if games is None else self.board[games]
        label = (self.label if games is None else self.label[games]).astype(np.int32)
        B, P = board.shape
        ext = self._extended(board)
        base = (np.arange(B, dtype=np.int32) * (P + 1))[:, None, None]
        # liberties: distinct (group, empty point) pairs over the 4 neighbours of every empty point
        keys = np.take(label.ravel(), base + self.nbr32)  # (B, P, 4) neighbour labels
        counted = (ext[:, :P, None] == 0) & (keys < P)
        for d in range(1, 4):  # a group touching an empty point from two sides counts once
            for e in range(d):
                counted[:, :, d] &= keys[:, :, d] != keys[:, :, e]
        keys += base
        libs = np.bincount(keys[counted], minlength=B * (P + 1))
        libs_at = np.where(label < P, np.take(libs, base[:, :, 0] + label), 0)
        return ext, label, libs_at

    # --- rules ------------------------------------------------------------------------------------------------
    def legal_mask(self) -> np.ndarray:
        """(B, N²+1) bool: legal points (empty, not suicide, not a ko violation) and pass; all False once over."""
        B, P = self.board.shape
        ext, label, libs_at = self.groups()
        c = self.to_play[:, None, None]
        ncol, nlibs, nlab = ext[:, self.nbr], libs_at[:, self.nbr], label[:, self.nbr]
        captures = (ncol == -c) & (nlibs == 1)
        legal = (self.board == 0) & (
            (ncol == 0).any(-1) | ((ncol == c) & (nlibs >= 2)).any(-1) | captures.any(-1))
        rows = np.arange(B)
        has_ko = self.ko >= 0
        legal[rows[has_ko], self.ko[has_ko]] = False
        if self.ko_rule == "positional" and self.captured.any():
            # until a game's first capture its positions only grow, so no move can recreate one of them
            g = np.flatnonzero(self.captured)
            legal[g] &= ~self._repeats(g, ext[g], label[g], captures[g], nlab[g])
        mask = np.concatenate([legal, np.ones((B, 1), bool)], axis=1)
        mask[self.done] = False
        return mask

    def own_eyes(self) -> np.ndarray:
        """(B, N²) bool: the mover's own eyes, empty points whose every neighbour on the board is the mover's
        stone, with at most one diagonal point the opponent's (none on the edge). Filling one only takes a
        liberty from one's own group; the rules allow it, a settling search does not (``settling_moves``)."""
        ext, c = self._extended(self.board), self.to_play[:, None, None]
        P = self.num_points
        around = ext[:, self.nbr]
        surrounded = ((around == c) | (around == OFF)).all(-1)
        diag = ext[:, self.diag]
        opponent_diagonals = (diag == -c).sum(-1)
        edge = (diag == OFF).any(-1)
        return (ext[:, :P] == 0) & surrounded & (opponent_diagonals <= np.where(edge, 0, 1))

    def settling_moves(self, legal: np.ndarray) -> np.ndarray:
        """``legal`` (this batch's legal_mask) narrowed for a search that plays a game out to a settled board:
        no filling of one's own eyes, and no pass while another move is left, except the pass that wins the game
        on the area count right after the opponent's pass. Games then end when neither side has a move but
        eye-filling, on a board whose Tromp-Taylor count is the game's true result (a CPU-sized network cannot
        judge an early pass; the book's search passes freely)."""
        legal = legal.copy()
        legal[:, :-1] &= ~self.own_eyes()
        forced = ~legal[:, :-1].any(-1)
        winning = self.passes > 0
        if winning.any():
            g = np.flatnonzero(winning)
            winning[g] = self.score(g) * self.to_play[g] > 0
        legal[:, -1] &= forced | winning
        return legal

    def _repeats(self, games, ext, label, captures, nlab) -> np.ndarray:
        """(G, N²) bool: in ``games``, a stone at the point would recreate an earlier board (positional superko)."""
        B, P = len(games), self.num_points
        rows = np.arange(B)[:, None]
        colour_idx = np.where(ext[:, :P] == 1, 0, 1)
        stone_key = np.where(ext[:, :P] != 0, self.zobrist[colour_idx, np.arange(P)], np.uint64(0))
        group_key = np.zeros((B, P + 1), np.uint64)  # XOR of the keys of each group's stones
        np.bitwise_xor.at(group_key, (np.broadcast_to(rows, (B, P)), label[:, :P]), stone_key)
        new_hash = self.hash[games, None] ^ self.zobrist[np.where(self.to_play[games] == BLACK, 0, 1)[:, None],
                                                          np.arange(P)]
        for d in range(4):  # remove each distinct captured neighbour group once
            fresh = captures[:, :, d].copy()
            for e in range(d):
                fresh &= ~(captures[:, :, e] & (nlab[:, :, e] == nlab[:, :, d]))
            new_hash ^= np.where(fresh, group_key[rows, nlab[:, :, d]], np.uint64(0))
        return (new_hash[:, :, None] == self.hashes[games, None, :]).any(-1)

    def _play(self, games: np.ndarray, actions: np.ndarray) -> None:
        P = self.num_points
        colour = self.to_play[games]
        is_pass = actions == P
        self.passes[games] = np.where(is_pass, self.passes[games] + 1, 0)
        self.ko[games] = -1
        stones, points = games[~is_pass], actions[~is_pass]
        if len(stones):
            c = colour[~is_pass]
            board = self.board[stones]
            ext, label, libs_at = self.groups(stones)
            rows = np.arange(len(stones))
            nb = self.nbr[points]  # (L, 4)
            ncol, nlibs, nlab = ext[rows[:, None], nb], libs_at[rows[:, None], nb], label[rows[:, None], nb]
            cap_label = np.where((ncol == -c[:, None]) & (nlibs == 1), nlab, P + 1)  # P+1 matches no point
            captured = (label[:, :P, None] == cap_label[:, None, :]).any(-1)
            board[captured] = 0
            board[rows, points] = c
            self.board[stones] = board
            # labels: captured stones leave; the new stone joins its own neighbours' groups under their least label
            label[:, :P][captured] = P
            own = np.where(ncol == c[:, None], nlab, P)  # (L, 4)
            joined = ((label[:, :P, None] == own[:, None, :]) & (label[:, :P, None] < P)).any(-1)
            least = np.minimum(points, own.min(1))
            label[:, :P] = np.where(joined, least[:, None], label[:, :P])
            label[rows, points] = least
            self.label[stones] = label
            key_colour = np.where(c == BLACK, 0, 1)
            removed_key = np.where(captured, self.zobrist[(1 - key_colour)[:, None], np.arange(P)], np.uint64(0))
            self.hash[stones] ^= self.zobrist[key_colour, points] ^ np.bitwise_xor.reduce(removed_key, axis=1)
            single = (captured.sum(1) == 1) & ~(ncol == c[:, None]).any(1) & ~(ncol == 0).any(1)
            self.ko[stones] = np.where(single, captured.argmax(1), -1)  # simple ko: the lone stone just taken
            self.captured[stones] |= captured.any(1)
        self.hashes[games, self.move_count[games] + 1] = self.hash[games]
        end = (self.passes[games] >= 2) | (self.move_count[games] + 1 >= self.max_moves)
        if end.any():
            ended = games[end]
            self.done[ended] = True
            self.winner[ended] = np.sign(self.score(ended)).astype(np.int8)

    # --- scoring ----------------------------------------------------------------------------------------------
    def score(self, games=None) -> np.ndarray:
        """Tromp-Taylor area score, black minus white minus komi, for ``games`` (default all)."""
        board = self.board if games is None else self.board[games]
        ext = self._extended(board)
        empty = ext[:, : self.num_points] == 0
        area = {}
        for colour in (1, -1):
            reach = np.zeros_like(ext, dtype=bool)
            reach[:, : self.num_points] = empty & (ext[:, self.nbr] == colour).any(-1)
            while True:  # spread through empty points
                grown = reach.copy()
                grown[:, : self.num_points] |= empty & reach[:, self.nbr].any(-1)
                if np.array_equal(grown, reach):
                    break
                reach = grown
            area[colour] = reach[:, : self.num_points]
        black = (board == 1).sum(1) + (area[1] & ~area[-1]).sum(1)
        white = (board == -1).sum(1) + (area[-1] & ~area[1]).sum(1)
        return black - white - self.komi

    def result_string(self, game: int = 0) -> str:
        if not self.done[game]:
            return ""
        if self.passes[game] >= 2 or self.move_count[game] >= self.max_moves:
            return score_string(float(self.score([game])[0]))
        return super().result_string(game)

    def _sgf_rules(self) -> str:
        return f"KM[{self.komi:g}]RU[Chinese]"
