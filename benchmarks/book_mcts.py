"""The book's own search (``mcts_v2.parallel_uct_search``) timed on this machine, for ``benchmarks.mcts_speed``.

The book's code is not part of this project. Point ``--book-code`` at a checkout of its repository (the folder
that holds ``alpha_zero/``); nothing of it is copied here, it is imported from there. It was written for the old
``gym`` package, ``six`` and ``sgf``: the few names it takes from them at import are given from gymnasium and the
standard library before the import (the search never calls them).

What is timed, per case, the way the book's actor plays a move: from a position ``--opening`` random legal moves
into a game (the book's env, seeded), one ``parallel_uct_search`` from a fresh root (no tree reuse, so every
simulation of the count is run in the timed call), ``num_parallel`` 8, the book's c_puct constants, its network
class at the book's sizes in eval mode, its ``eval_position`` (softmax and numpy conversion included), one thread.
Simulations are counted as the book's loop counts them: the visits the root gained, its first expansion and the
up to 7 extra leaves of its last batch included (ours counts games × simulations asked for, so this leans towards
the book by up to ~4%). The number of positions the network evaluated is reported beside it: it differs where
leaves collide in a batch or reach the game's end.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import sys
import time
import types
from pathlib import Path

import numpy as np

BOOK_NETS = {  # the book's sizes: training_go.py (10 × 128, FC 128) and training_gomoku.py (10 × 40, FC 80)
    "go": dict(num_res_block=10, num_filters=128, num_fc_units=128, gomoku=False),
    "gomoku": dict(num_res_block=10, num_filters=40, num_fc_units=80, gomoku=True),
}


@contextlib.contextmanager
def _old_dependencies(board_size: int):
    """While the book's modules are imported: the names they take from gym, six and sgf (from gymnasium and io)
    and $BOARD_SIZE. Both are taken away afterwards: a stand-in ``gym`` left in sys.modules would make other code
    (TorchRL's gym backend) take it for the real package."""
    import gymnasium

    gym = types.ModuleType("gym")
    gym.Env, gym.spaces = gymnasium.Env, gymnasium.spaces
    six = types.ModuleType("six")
    six.StringIO = io.StringIO
    shims = {"gym": gym, "gym.spaces": gymnasium.spaces, "six": six, "sgf": types.ModuleType("sgf")}  # sgf: export
    added = [name for name in shims if name not in sys.modules]
    sys.modules.update({name: shims[name] for name in added})
    board = os.environ.get("BOARD_SIZE")
    os.environ["BOARD_SIZE"] = str(board_size)  # the book's Go engine reads N from it at import
    try:
        yield
    finally:
        for name in added:
            sys.modules.pop(name, None)
        if board is None:
            os.environ.pop("BOARD_SIZE", None)
        else:
            os.environ["BOARD_SIZE"] = board


def load(book_code: str | Path, game: str, board_size: int) -> types.SimpleNamespace:
    """The book's mcts_v2, network and ``game``'s env, imported from ``book_code``.

    The book's Go engine reads its board size N from $BOARD_SIZE once, at import, so its modules are imported
    afresh for every Go board size asked for (checked: an engine of another size would time another game)."""
    root = Path(book_code).expanduser().resolve()
    if not (root / "alpha_zero" / "core" / "mcts_v2.py").is_file():
        raise SystemExit(f"--book-code: {root} holds no alpha_zero/core/mcts_v2.py (give the folder of a checkout "
                         "of the book's AlphaZero repository, the one with alpha_zero/ in it)")
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    env_module = "alpha_zero.envs.go" if game == "go" else "alpha_zero.envs.gomoku"
    if game == "go":
        for name in ("alpha_zero.envs.go", "alpha_zero.envs.go_engine", "alpha_zero.utils.sgf_wrapper"):
            sys.modules.pop(name, None)  # (Gomoku's env imports the engine too, through sgf_wrapper)
            package, _, attr = name.rpartition(".")
            if package in sys.modules and hasattr(sys.modules[package], attr):
                delattr(sys.modules[package], attr)  # else `from package import attr` finds the old one
    with _old_dependencies(board_size):
        book = types.SimpleNamespace(mcts=importlib.import_module("alpha_zero.core.mcts_v2"),
                                     network=importlib.import_module("alpha_zero.core.network"),
                                     env=importlib.import_module(env_module))
    if game == "go" and book.env.go.N != board_size:
        raise RuntimeError(f"the book's Go engine was imported for N = {book.env.go.N}, not {board_size}")
    return book


def measure(book_code: str | Path, game: str, board_size: int, simulations: int, *, network: bool,
            positions: int = 3, opening: int = 10, seed: int = 0) -> dict:
    """Simulations/s of the book's search on ``positions`` positions (see the module docstring)."""
    import torch

    book = load(book_code, game, board_size)
    env = book.env.GoEnv(komi=7.5) if game == "go" else book.env.GomokuEnv(board_size=board_size)
    if env.observation_space.shape[-1] != board_size:
        raise RuntimeError(f"the book's {game} env has a {env.observation_space.shape[-1]}-line board, "
                           f"not {board_size}")
    evaluated = [0]
    if network:
        c, h, w = env.observation_space.shape
        net = book.network.AlphaZeroNet((c, h, w), env.action_dim, **BOOK_NETS[game]).eval()

        @torch.no_grad()
        def eval_position(state, batched=False):  # as the book's pipeline.create_mcts_player builds it
            if not batched:
                state = state[None, ...]
            x = torch.from_numpy(state).to(dtype=torch.float32)
            logits, v = net(x)
            evaluated[0] += x.shape[0]
            pi = torch.softmax(logits, dim=-1).numpy()
            v = np.squeeze(v.numpy(), axis=1).tolist()
            pi = [pi[i] for i in range(x.shape[0])]
            return (pi, v) if batched else (pi[0], v[0])
    else:
        def eval_position(state, batched=False):  # the tree alone: a uniform prior and value 0
            n = state.shape[0] if batched else 1
            evaluated[0] += n
            pi = np.full(env.action_dim, 1.0 / env.action_dim, dtype=np.float32)
            return ([pi.copy() for _ in range(n)], [0.0] * n) if batched else (pi, 0.0)

    rng = np.random.default_rng(seed)
    np.random.seed(seed)
    sims, wall = 0, 0.0
    for _ in range(positions):
        env.reset()
        for _ in range(opening):
            legal = np.flatnonzero(env.legal_actions)
            if game == "go":
                legal = legal[legal != env.pass_move]
            env.step(int(rng.choice(legal)))
        t0 = time.perf_counter()
        m = book.mcts  # a fresh root, expanded as parallel_uct_search does when given none (kept to count it)
        prior, value = eval_position(env.observation(), False)
        root = m.Node(to_play=env.to_play, num_actions=env.action_dim, parent=m.DummyNode())
        m.expand(root, prior)
        m.backup(root, value)
        m.parallel_uct_search(env=env, eval_func=eval_position, root_node=root, c_puct_base=19652,
                              c_puct_init=1.25, num_simulations=simulations, num_parallel=8, deterministic=True)
        wall += time.perf_counter() - t0
        sims += int(root.N)  # the book's loop count: visits of the root (its first expansion included)
    return {"sims_per_s": sims / wall, "net_positions_per_s": evaluated[0] / wall, "wall_s": wall,
            "simulations": sims, "positions": positions}
