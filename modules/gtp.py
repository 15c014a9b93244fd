"""GTP v2 (the Go Text Protocol) both ways: our engine answering commands, and a client driving another engine.

``GTPEngine.handle(line)`` answers one command line with "= result" or "? reason" (plus the blank line GTP ends
every response with); malformed or illegal input gets "? …" and the engine goes on. The search is chapter 14's
MCTS (modules/mcts.py) with an injected evaluation function: a network, or a uniform prior and zero value.
"""

from __future__ import annotations

import subprocess

import numpy as np

from envs.board import BLACK, WHITE, Go
from envs.board.go import score_string
from modules import gumbel, mcts

COMMANDS = ("protocol_version", "name", "version", "known_command", "list_commands", "boardsize", "clear_board",
            "komi", "play", "genmove", "undo", "showboard", "final_score", "quit")
COLOURS = {"b": BLACK, "black": BLACK, "w": WHITE, "white": WHITE}
NAME, VERSION = "art-of-rl-alphazero", "0.1"


class GTPError(ValueError):
    """A command the engine refuses: GTP's "? reason"."""


class GTPEngine:
    def __init__(self, evaluate=mcts.uniform_evaluator, num_simulations: int = 200, *, board_size: int = 9,
                 komi: float = 7.5, ko: str = "positional", leaves_per_round: int = 8, has_network: bool = False,
                 resign_threshold: float = -0.9, seed: int = 0, pass_after: int = 0,
                 settle: bool = False, search: str = "puct"):
        if search not in ("puct", "gumbel"):
            raise ValueError(f"search must be puct or gumbel, got {search!r}")
        self.evaluate, self.num_simulations, self.leaves_per_round = evaluate, num_simulations, leaves_per_round
        self.search = search  # gumbel: the move is Sequential Halving's best (no Gumbel noise), not the most visited
        self.pass_after = pass_after  # its own searches: no pass before this move (the opponent may pass any time)
        self.settle = settle  # its own searches: no own-eye fills, a pass only when forced or winning
        self.ko, self.komi, self.has_network, self.resign_threshold = ko, float(komi), has_network, resign_threshold
        self.rng = np.random.default_rng(seed)
        self.quit = False
        self._new_game(board_size)

    # --- the game ---------------------------------------------------------------------------------------------
    def _new_game(self, size: int) -> None:
        # no move limit of its own: the controller decides when a game ends
        self.game = Go(1, size, komi=self.komi, ko=self.ko, max_moves=8 * size * size)
        self.undo_stack: list[Go] = []

    def _move(self, colour: int, action: int) -> None:
        g = self.game
        g.done[:] = False  # a controller may play on after two passes (e.g. to settle dead stones)
        g.to_play[:] = colour  # GTP lets either colour move: the controller keeps the turn
        if not g.legal_mask()[0, action]:
            raise GTPError("illegal move")
        if g.move_count[0] >= g.max_moves - 1:
            raise GTPError("too many moves")
        self.undo_stack.append(g.take([0]))
        g.step([action], check=False)

    def _vertex(self, text: str) -> int:
        try:
            return self.game.gtp_to_action(text)
        except ValueError as e:
            raise GTPError(str(e).split(" for ")[0]) from None

    def genmove(self, colour: int) -> str:
        g = self.game
        g.done[:] = False
        g.to_play[:] = colour
        legal = g.legal_mask()[0]
        if not legal[:-1].any():
            self._move(colour, g.pass_action)
            return "pass"
        tree = mcts.new_tree(g, self.num_simulations + self.leaves_per_round + 2, self.pass_after, self.settle)
        chosen = None
        if self.search == "gumbel":
            chosen = int(gumbel.gumbel_search(tree, self.evaluate, self.num_simulations, self.rng, gumbel_scale=0.0,
                                              leaves_per_round=self.leaves_per_round).action[0])
        else:
            mcts.search(tree, self.evaluate, self.num_simulations, leaves_per_round=self.leaves_per_round,
                        rng=self.rng)
        if self.has_network and g.move_count[0] > 20 and tree.root_value()[0] < self.resign_threshold:
            return "resign"
        searched = tree.legal[0, 0]  # legal moves, less what the search rules leave out (--settle: own eyes)
        visits = np.where(searched, tree.root_visits()[0], -2).astype(np.float64)
        opponent_passed = g.move_count[0] > 0 and g.moves[0, g.move_count[0] - 1] == g.pass_action
        if opponent_passed and g.score()[0] * colour > 0:  # (the count only when it can matter)
            action = g.pass_action  # passing now ends the game, won on the area count
        elif chosen is not None:
            action = chosen
        else:
            if not self.has_network and searched[:-1].any():  # a uniform search cannot judge a pass: it
                visits[-1] = -1  # passes only when it must
            best = np.flatnonzero(visits == visits.max())
            action = int(self.rng.choice(best))
        self._move(colour, action)
        return g.action_to_gtp(action)

    def final_score(self) -> str:
        return score_string(float(self.game.score()[0]))

    # --- the protocol -----------------------------------------------------------------------------------------
    def handle(self, line: str) -> str | None:
        """The full response to one line (None for an empty or comment line)."""
        line = "".join(ch for ch in line.split("#", 1)[0] if ch == "\t" or ch >= " ").replace("\t", " ").strip()
        if not line:
            return None
        words = line.split()
        ident = ""
        if words[0].isdigit():
            ident, words = words[0], words[1:]
            if not words:
                return f"?{ident} missing command\n\n"
        try:
            return f"={ident} {self._run(words[0].lower(), words[1:])}".rstrip(" ") + "\n\n"
        except GTPError as e:
            return f"?{ident} {e}\n\n"

    def _run(self, cmd: str, args: list[str]) -> str:
        def need(n: int) -> None:
            if len(args) < n:
                raise GTPError("syntax error")

        if cmd == "protocol_version":
            return "2"
        if cmd == "name":
            return NAME
        if cmd == "version":
            return VERSION
        if cmd == "known_command":
            need(1)
            return "true" if args[0].lower() in COMMANDS else "false"
        if cmd == "list_commands":
            return "\n".join(COMMANDS)
        if cmd == "quit":
            self.quit = True
            return ""
        if cmd == "boardsize":
            need(1)
            if not args[0].isdigit() or not 2 <= int(args[0]) <= 25:
                raise GTPError("unacceptable size")
            self._new_game(int(args[0]))
            return ""
        if cmd == "clear_board":
            self._new_game(self.game.size)
            return ""
        if cmd == "komi":
            need(1)
            try:
                self.komi = float(args[0])
            except ValueError:
                raise GTPError("syntax error") from None
            self.game.komi = self.komi
            return ""
        if cmd in ("play", "genmove"):
            need(2 if cmd == "play" else 1)
            colour = COLOURS.get(args[0].lower())
            if colour is None:
                raise GTPError("syntax error")
            if cmd == "genmove":
                return self.genmove(colour)
            if args[1].lower() == "resign":
                return ""
            self._move(colour, self._vertex(args[1]))
            return ""
        if cmd == "undo":
            if not self.undo_stack:
                raise GTPError("cannot undo")
            self.game = self.undo_stack.pop()
            return ""
        if cmd == "showboard":
            return "\n" + self.game.render(0)
        if cmd == "final_score":
            return self.final_score()
        raise GTPError("unknown command")


class GTPClient:
    """Drives a GTP engine in a subprocess: ``send("genmove b")`` returns the result text or raises GTPError."""

    def __init__(self, command: list[str], name: str | None = None):
        self.command, self.name = command, name or command[0]
        try:
            self.proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL, text=True, bufsize=1)
        except OSError as e:
            raise GTPError(f"cannot start engine {' '.join(command)!r}: {e.strerror}") from None

    def send(self, command: str) -> str:
        if self.proc.poll() is not None:
            raise GTPError(f"engine {self.name} has exited (code {self.proc.returncode})")
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        lines = []
        while True:
            line = self.proc.stdout.readline()
            if line == "":
                raise GTPError(f"engine {self.name} closed its output after {command!r}")
            line = line.rstrip("\r\n")
            if line == "" and lines:
                break
            if line or lines:
                lines.append(line)
        head, rest = lines[0], lines[1:]
        text = "\n".join([head[1:].strip()] + rest).strip()
        if head.startswith("?"):
            raise GTPError(f"{self.name} answered {command!r} with: {text}")
        if not head.startswith("="):
            raise GTPError(f"{self.name} answered {command!r} with a line that is not GTP: {head!r}")
        return text

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                self.send("quit")
        except (GTPError, OSError):
            pass
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()


class EngineClient:
    """Our engine in this process behind GTPClient's interface (``send``, ``close``, ``name``), so the referee
    (play_game below) can play it against a subprocess engine without starting a second Python."""

    def __init__(self, engine: GTPEngine, name: str = NAME):
        self.engine, self.name = engine, name

    def send(self, command: str) -> str:
        reply = self.engine.handle(command).strip()
        if reply.startswith("?"):
            raise GTPError(f"{self.name} answered {command!r} with: {reply[1:].strip()}")
        return reply[1:].strip()

    def close(self) -> None:
        pass


def play_game(black, white, size: int, komi: float, ko: str, max_moves: int) -> dict:
    """One game between two started GTPClients (or EngineClients) refereed under our rules, as recipes/gtp_referee.py
    and recipes/alphazero.py play them; returns the record (result, moves, reason, SGF text)."""
    game = Go(1, size, komi=komi, ko=ko, max_moves=max_moves)
    clients = {BLACK: black, -BLACK: white}
    letter = {BLACK: "b", -BLACK: "w"}
    for c in (black, white):
        c.send(f"boardsize {size}")
        c.send("clear_board")
        c.send(f"komi {komi:g}")
    result, reason = None, "two passes"
    while not game.done[0]:
        colour = int(game.to_play[0])
        mover, other = clients[colour], clients[-colour]
        reply = mover.send(f"genmove {letter[colour]}").strip().lower()
        if reply == "resign":
            result, reason = f"{'W' if colour == BLACK else 'B'}+R", f"{mover.name} resigned"
            break
        try:
            action = game.gtp_to_action(reply)
            if not game.legal_mask()[0, action]:
                raise ValueError("illegal under our rules")
        except ValueError as e:
            result, reason = f"{'W' if colour == BLACK else 'B'}+F", f"{mover.name} played {reply!r}: {e}"
            break
        game.step([action], check=False)
        try:
            other.send(f"play {letter[colour]} {reply}")
        except GTPError as e:
            result, reason = "Void", f"rules disagree: {e}"
            break
    if result is None and game.move_count[0] >= game.max_moves and game.passes[0] < 2:
        reason = f"move limit {game.max_moves}"
    engine_scores, disputed_by = {}, []
    if result is None:
        result = score_string(float(game.score()[0]))
        for c in (black, white):  # what each engine makes of the end position (GNU Go removes dead stones)
            try:
                engine_scores[c.name] = c.send("final_score").strip()
            except GTPError:
                continue  # final_score is optional in GTP
            if engine_scores[c.name][:1].upper() != result[:1]:
                disputed_by.append(c.name)
    return {"result": result, "reason": reason, "moves": int(game.move_count[0]), "engine_scores": engine_scores,
            "disputed_by": disputed_by, "sgf": game.sgf(0, black=black.name, white=white.name, result=result)}


def gnugo_path() -> str | None:
    """Where GNU Go is installed (Debian puts it in /usr/games, often not on PATH), or None."""
    import shutil
    from pathlib import Path

    return shutil.which("gnugo") or ("/usr/games/gnugo" if Path("/usr/games/gnugo").exists() else None)


def gnugo_command(level: int, superko: bool = True) -> list[str]:
    """GNU Go as a GTP engine under area scoring, or ``[]`` when it is not installed (apt-get install -y gnugo).
    ``--capture-all-dead``: it removes the dead stones of its opponent before it passes. Without it GNU Go passes
    as soon as it judges the game over, and the referee's count of the board as it stands (Tromp-Taylor, no
    dead-stone removal) credits the opponent's dead stones as alive: a lost game can be scored as won."""
    path = gnugo_path()
    return [path, "--mode", "gtp", "--chinese-rules", "--capture-all-dead", "--level", str(level)] + (
        ["--positional-superko"] if superko else []) if path else []
