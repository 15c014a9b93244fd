"""Simulations per second of our batched MCTS against the book's mcts_v2, same networks, one CPU thread.

    .venv/bin/python -m benchmarks.mcts_speed                 # every case below (a few minutes)
    .venv/bin/python -m benchmarks.mcts_speed --games 1 16 64 --cases gomoku-tree
    .venv/bin/python -m benchmarks.mcts_speed --compile       # also the network through torch.compile

Cases: Gomoku 13×13 with the book's 10 × 40 network (380 simulations per move, the book's), Go 9×9 with its
10 × 128 "11b128" network (200 simulations), and each board with the tree alone (a uniform prior and value 0:
search and game stepping, no network). Each case searches from positions 10 random moves into a game, for B games
at once (``--games``), 8 leaves per game per round (the book's virtual-loss batch), and reports B × simulations /
wall time. Networks are untrained (random weights in eval mode): the speed of a forward pass does not depend on
the weights. The book's numbers were measured on this machine with the book's own code and nets (one thread, one
game at a time, 8 leaves per batch). Results are appended to benchmarks/out/mcts_speed.jsonl. Never run in CI.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.common import loadavg, log

OUT = Path("benchmarks/out/mcts_speed.jsonl")
BOOK = {"gomoku-net": 342.0, "go-net": 225.0, "gomoku-tree": 4200.0, "go-tree": 4200.0}  # sims/s, book's mcts_v2
CASES = {  # game, size, network sizes (None: tree alone), simulations per move
    "gomoku-net": ("gomoku", 13, dict(num_blocks=10, filters=40, fc=80, padding=3), 380),
    "go-net": ("go", 9, dict(num_blocks=10, filters=128, fc=128, padding=1), 200),
    "gomoku-tree": ("gomoku", 13, None, 380),
    "go-tree": ("go", 9, None, 200),
}


def positions(game: str, size: int, num_games: int, rng):
    from envs.board import make_game
    from modules.players import random_player

    g = make_game(game, num_games, size)
    for _ in range(10):
        g.step(random_player(g, rng), check=False)
    return g


def evaluator(case: str, compile_net: bool):
    from modules import mcts
    from modules.az_network import AlphaZeroNet, network_evaluator

    game, size, net_sizes, _ = CASES[case]
    if net_sizes is None:
        return mcts.uniform_evaluator, 0.0
    actions = size * size + (1 if game == "go" else 0)
    net = AlphaZeroNet(size, actions, **net_sizes).eval()
    t0 = time.perf_counter()
    evaluate = network_evaluator(net, compile=compile_net)
    if compile_net:  # the compile, timed apart from the search
        evaluate(positions(game, size, 8, np.random.default_rng(0)))
    return evaluate, time.perf_counter() - t0


def measure(case: str, num_games: int, compile_net: bool, seed: int = 0) -> dict:
    from modules import mcts

    game, size, _, sims = CASES[case]
    rng = np.random.default_rng(seed)
    evaluate, compile_s = evaluator(case, compile_net)
    roots = positions(game, size, num_games, rng)
    tree = mcts.new_tree(roots, sims + 9)
    t0 = time.perf_counter()
    mcts.search(tree, evaluate, sims, leaves_per_round=8, rng=rng)
    wall = time.perf_counter() - t0
    rate = num_games * sims / wall
    return {"case": case, "games": num_games, "simulations": sims, "compile": compile_net, "wall_s": round(wall, 2),
            "sims_per_s": round(rate, 1), "book_sims_per_s": BOOK[case], "ratio": round(rate / BOOK[case], 2),
            "compile_s": round(compile_s, 1), "loadavg": loadavg()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    p.add_argument("--games", nargs="+", type=int, default=[1, 16, 64, 256], help="games searched at once")
    p.add_argument("--compile", action="store_true", help="also measure the networks under torch.compile")
    args = p.parse_args()
    import torch

    from recipes.common.config import configure_process

    configure_process()
    torch.set_num_threads(1)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for case in args.cases:
        for compile_net in ([False, True] if args.compile and CASES[case][2] else [False]):
            for b in args.games:
                if CASES[case][2] is not None and b > 64:
                    continue  # a network case at 256 games takes minutes and batches no better than 64
                r = measure(case, b, compile_net)
                rows.append(r)
                with OUT.open("a") as f:
                    f.write(json.dumps(r) + "\n")
                log(f"{case:12s} {'compiled ' if compile_net else ''}B={b:4d}: {r['sims_per_s']:9.1f} sims/s "
                    f"(book {BOOK[case]:.0f}: {r['ratio']:.2f}x) in {r['wall_s']} s, load {r['loadavg']}")
    print("\n| case | games at once | network | our sims/s | book mcts_v2 sims/s | ratio |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['games']} | {'compiled' if r['compile'] else 'eager' if 'net' in r['case'] else '-'} "
              f"| {r['sims_per_s']:,.0f} | {r['book_sims_per_s']:,.0f} | {r['ratio']:.2f}x |")


if __name__ == "__main__":
    main()
