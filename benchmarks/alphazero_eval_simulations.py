"""How much does the evaluation's search add? Finished runs' final networks, each searching with several simulation
counts, the other settings the run's own: Gomoku's against pure MCTS rungs of the ladder (random rollouts),
tic-tac-toe's against every line of perfect play (modules/minimax.py, ``Minimax.every_line``).

    .venv/bin/python -m benchmarks.alphazero_eval_simulations benchmarks/out/alphazero_search/gumbel-6x6k4-seed0 \\
        --simulations 32 256 --rungs 1000 --games 200
    .venv/bin/python -m benchmarks.alphazero_eval_simulations <tic-tac-toe run>... --simulations 8 16 32

Every Gomoku (network, simulations, rung) match plays ``--games`` games, colours alternating, its move choices seeded
by --seed alike for every simulation count; a tic-tac-toe row counts the positions where the network moved and the
moves that lose against perfect play (no sampling: every first move, both colours, every best reply). One row per
match goes to docs/results/alphazero_eval_simulations.jsonl. Never run in CI.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS, append_rows, command_line

OUT = RESULTS / "alphazero_eval_simulations.jsonl"


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+", help="recipes.alphazero Gomoku or tic-tac-toe run directories (config.json, "
                   "checkpoint.pt)")
    p.add_argument("--simulations", type=int, nargs="+", default=[32, 256], help="the network's simulations per move")
    p.add_argument("--rungs", type=int, nargs="+", default=[1000], help="pure MCTS playouts per move (default 1000)")
    p.add_argument("--games", type=int, default=200, help="games per match (default 200)")
    p.add_argument("--seed", type=int, default=7, help="seed of the matches' move choices (default 7)")
    p.add_argument("--out", default=str(OUT), help=f"JSON lines file the rows are appended to (default {OUT})")
    args = p.parse_args(argv)
    for run in args.run_dirs:
        if not (Path(run) / "config.json").is_file():
            p.error(f"{run} is not a run directory of recipes.alphazero (no config.json)")
    if min(args.simulations + args.rungs + [args.games]) < 1:
        p.error("--simulations, --rungs and --games must be positive")
    from recipes.common.config import configure_process, saved_options

    configure_process()
    from modules.az_network import network_evaluator, read_network
    from modules.mcts_ladder import rung_player
    from recipes import alphazero

    rows = []
    for run in args.run_dirs:
        cfg = alphazero.Config(**saved_options(alphazero.Config, run))
        if cfg.env != "gomoku":
            p.error(f"{run}: a {cfg.env} run; the ladder and perfect play are Gomoku's")
        evaluate = network_evaluator(read_network(run, cfg.board_size).eval())
        board = f"{cfg.board_size}x{cfg.board_size} k{cfg.win_length}"
        solver = alphazero.perfect_play(cfg)  # the evaluator's: every line of it, no sampling
        if solver is not None:
            for sims in args.simulations:
                t = time.perf_counter()
                me = alphazero.eval_player(cfg, evaluate, sims, opening_moves=0)  # τ 0 / no Gumbel noise throughout
                seen = solver.every_line(me, np.random.default_rng(args.seed))
                rows.append(dict(run_dir=str(run), board=board, seed=cfg.seed, search=cfg.search,
                                 train_simulations=cfg.num_simulations, simulations=sims,
                                 opponent="perfect play, every line", **seen,
                                 seconds=round(time.perf_counter() - t, 1)))
                print(f"{run}: {sims} simulations against every line of perfect play: {seen['losing_moves']} losing "
                      f"moves in {seen['positions']} positions ({rows[-1]['seconds']:.0f} s)", flush=True)
            continue
        for rung in args.rungs:
            for sims in args.simulations:
                rng = np.random.default_rng(args.seed)
                t = time.perf_counter()
                me = alphazero.eval_player(cfg, evaluate, sims)
                score = float(alphazero.match_scores(cfg, me, rung_player(rung, rng), args.games, rng).mean())
                row = dict(run_dir=str(run), board=board,
                           seed=cfg.seed, search=cfg.search, train_simulations=cfg.num_simulations,
                           simulations=sims, rung=rung, games=args.games, score=score,
                           seconds=round(time.perf_counter() - t, 1))
                print(f"{run}: {sims} simulations against MCTS-{rung}: {score:.3f} of {args.games} games "
                      f"({row['seconds']:.0f} s)", flush=True)
                rows.append(row)
    append_rows(Path(args.out), rows, command_line("benchmarks.alphazero_eval_simulations", argv))
    return rows


if __name__ == "__main__":
    main()
