"""Simulations per second of our batched MCTS against the book's mcts_v2, same networks, one CPU thread.

    .venv/bin/python -m benchmarks.mcts_speed                 # every case below (a few minutes)
    .venv/bin/python -m benchmarks.mcts_speed --games 1 16 64 --cases gomoku-tree
    .venv/bin/python -m benchmarks.mcts_speed --compile       # also the network through torch.compile
    .venv/bin/python -m benchmarks.mcts_speed --book-code ~/src/alpha_zero   # the book's search in the same run

Cases: Gomoku 13×13 with the book's 10 × 40 network (380 simulations per move, the book's), Go 9×9 with its
10 × 128 "11b128" network (200 simulations), and each board with the tree alone (a uniform prior and value 0:
search and game stepping, no network). Each case searches from positions 10 random moves into a game, for B games
at once (``--games``), 8 leaves per game per round (the book's virtual-loss batch), and reports B × simulations /
wall time. Networks are untrained (random weights in eval mode): the speed of a forward pass does not depend on
the weights. With ``--book-code DIR`` (a checkout of the book's AlphaZero repository) the book's own
``parallel_uct_search`` with its own nets is timed in the same run, case by case, before ours (one thread, one game
at a time, 8 leaves per batch, fresh roots: ``benchmarks/book_mcts.py``), and the ratios are against it. Without
it they are against the figures recorded in the issue (``BOOK``, measured on an earlier day). Results go to
docs/results/mcts_speed.json (``--out``). Never run in CI.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS, command_line, loadavg, log, write_results

OUT = RESULTS / "mcts_speed.json"
BOOK = {"gomoku-net": 342.0, "go-net": 225.0, "gomoku-tree": 4200.0, "go-tree": 4200.0}  # sims/s recorded in the issue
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


def measure_book(case: str, book_code: str, positions: int) -> dict:
    """The book's mcts_v2 on this case, one game at a time (benchmarks/book_mcts.py)."""
    from benchmarks import book_mcts

    game, size, net_sizes, sims = CASES[case]
    r = book_mcts.measure(book_code, game, size, sims, network=net_sizes is not None, positions=positions)
    return {"case": case, "side": "book", "games": 1, "simulations": sims, "wall_s": round(r["wall_s"], 2),
            "sims_per_s": round(r["sims_per_s"], 1), "net_positions_per_s": round(r["net_positions_per_s"], 1),
            "positions": positions, "loadavg": loadavg()}


def measure(case: str, num_games: int, compile_net: bool, book_rate: float, seed: int = 0) -> dict:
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
    return {"case": case, "side": "ours", "games": num_games, "simulations": sims, "compile": compile_net,
            "wall_s": round(wall, 2), "sims_per_s": round(rate, 1), "book_sims_per_s": book_rate,
            "ratio": round(rate / book_rate, 2),
            "compile_s": round(compile_s, 1), "loadavg": loadavg()}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    p.add_argument("--games", nargs="+", type=int, default=[1, 16, 64, 256], help="games searched at once")
    p.add_argument("--compile", action="store_true", help="also measure the networks under torch.compile")
    p.add_argument("--book-code", metavar="DIR", default=None,
                   help="a checkout of the book's AlphaZero repository (the folder holding alpha_zero/): time its "
                        "mcts_v2 in this run and take the ratios against it (default: the recorded figures)")
    p.add_argument("--book-positions", type=int, default=3, metavar="K",
                   help="positions the book's search is timed on, per case (default 3)")
    p.add_argument("--out", type=Path, default=OUT, help=f"JSON file to write (default {OUT})")
    args = p.parse_args(argv)
    if args.book_positions < 1:
        p.error(f"--book-positions must be at least 1, got {args.book_positions}")
    import torch

    from recipes.common.config import configure_process

    configure_process()
    torch.set_num_threads(1)
    rows = []
    record = rows.append

    for case in args.cases:
        book_rate, book_label = BOOK[case], "recorded"
        if args.book_code:
            r = measure_book(case, args.book_code, args.book_positions)
            record(r)
            book_rate, book_label = r["sims_per_s"], "this run"
            log(f"{case:12s} book mcts_v2 B=   1: {r['sims_per_s']:9.1f} sims/s ({r['net_positions_per_s']:.1f} "
                f"net positions/s) in {r['wall_s']} s, load {r['loadavg']}")
        for compile_net in ([False, True] if args.compile and CASES[case][2] else [False]):
            for b in args.games:
                if CASES[case][2] is not None and b > 64:
                    continue  # a network case at 256 games takes minutes and batches no better than 64
                r = measure(case, b, compile_net, book_rate)
                r["book_measured"] = book_label
                record(r)
                log(f"{case:12s} {'compiled ' if compile_net else ''}B={b:4d}: {r['sims_per_s']:9.1f} sims/s "
                    f"(book {book_rate:.0f}, {book_label}: {r['ratio']:.2f}x) in {r['wall_s']} s, load {r['loadavg']}")
    print("\n| case | games at once | network | our sims/s | book mcts_v2 sims/s | book measured | ratio |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if r["side"] == "ours":
            net = "compiled" if r["compile"] else "eager" if "net" in r["case"] else "-"
            print(f"| {r['case']} | {r['games']} | {net} | {r['sims_per_s']:,.0f} | {r['book_sims_per_s']:,.0f} "
                  f"| {r['book_measured']} | {r['ratio']:.2f}x |")
    command = command_line("benchmarks.mcts_speed", argv)
    if args.book_code:  # where the book's code lay on this machine says nothing to a reader
        command = command.replace(args.book_code, "<checkout of the book repository>")
    out = dict(rows=rows)
    write_results(args.out, out, command)
    return out


if __name__ == "__main__":
    main()
