"""Calibrates the ladder of pure MCTS players that the AlphaZero evaluation rates Gomoku networks on
(modules/mcts_ladder.py): rung-vs-rung matches on one board, one CPU thread, and their Bradley-Terry ratings with
MCTS at 1,000 playouts held at 0.

    .venv/bin/python -m benchmarks.mcts_ladder --board-size 6 --win-length 4      # Gomoku 6×6, k 4
    .venv/bin/python -m benchmarks.mcts_ladder --board-size 8 --win-length 5      # Gomoku 8×8, k 5
    .venv/bin/python -m benchmarks.mcts_ladder --board-size 4 --win-length 3 --rungs 8 16 --games 4 --quick

Each rung plays the next one and the one after it (``--games`` games per pair, colours alternating; the rungs
search with the evaluation's settings: UCB1 c 1, 8 leaves per round, τ 1 for 2 opening moves). The board's entry,
with its whole record, the wall time and the command, date, commit and machine, goes into modules/mcts_ladder.json
(the calibrations the evaluator reads; other boards kept) and is appended to docs/results/mcts_ladder.jsonl (the
table on the AlphaZero page). ``--quick`` writes both under benchmarks/out/ instead: a smoke run's numbers must
not replace the measured ones. CPU-heavy: run one board at a time. Never run in CI.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS, SCRATCH, append_rows, command_line, loadavg, log, provenance
from modules import mcts_ladder

RESULTS_FILE = RESULTS / "mcts_ladder.jsonl"


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--board-size", type=int, required=True)
    p.add_argument("--win-length", type=int, required=True)
    p.add_argument("--rungs", type=int, nargs="+", default=list(mcts_ladder.RUNGS), help="playouts per move")
    p.add_argument("--games", type=int, default=200, help="games per pair of rungs (default 200)")
    p.add_argument("--leaves-per-round", type=int, default=8)
    p.add_argument("--opening-moves", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="write under benchmarks/out/ (a smoke run)")
    p.add_argument("--shipped", type=Path, default=None, help=f"calibration file (default {mcts_ladder.SHIPPED})")
    p.add_argument("--results", type=Path, default=None, help=f"JSON-lines results (default {RESULTS_FILE})")
    args = p.parse_args(argv)
    if args.games < 2 or min(args.rungs) < 1:
        p.error("--games must be at least 2 and every rung at least 1 playout")
    import torch

    from envs.board import Gomoku
    from recipes.common.config import configure_process

    configure_process()
    torch.set_num_threads(1)
    shipped = args.shipped or (SCRATCH / "mcts_ladder.json" if args.quick else mcts_ladder.SHIPPED)
    results = args.results or (SCRATCH / "mcts_ladder.jsonl" if args.quick else RESULTS_FILE)
    board = mcts_ladder.board_name(args.board_size, args.win_length)
    log(f"{board}: {len(mcts_ladder.calibration_pairs(args.rungs))} pairs of rungs, {args.games} games each, "
        f"load {loadavg()}")
    entry = mcts_ladder.calibrate(lambda n: Gomoku(n, args.board_size, args.win_length), args.rungs, args.games,
                                  np.random.default_rng(args.seed), leaves_per_round=args.leaves_per_round,
                                  opening_moves=args.opening_moves, log=log)
    command = command_line("benchmarks.mcts_ladder", argv)
    entry = {**entry, "seed": args.seed, "loadavg": loadavg(), **provenance(command)}
    mcts_ladder.write_calibration(shipped, board, entry)
    append_rows(results, [{"board": board, **entry}])
    print(f"\n| {board} | " + " | ".join(f"MCTS-{k}: {v:+.0f} ± {entry['se'][k]:.0f}"
                                         for k, v in entry["ratings"].items()) + f" | {entry['seconds']:.0f} s |")
    print(f"wrote {shipped} and {results}")
    return entry


if __name__ == "__main__":
    main()
