"""Did an AlphaZero run learn? Its final network against the untrained network θ₀ of the same options, and both
against a random player, with the run's own search settings (and without --settle, on Go).

    .venv/bin/python -m benchmarks.alphazero_vs_initial runs/alphazero/<timestamp>
    .venv/bin/python -m benchmarks.alphazero_vs_initial /tmp/go9 --games 64 --simulations 48

θ₀ is an untrained network of the run's sizes (``make_network``, initialised under the run's seed), a reference
that never drifts. It matters where random play is no measure: on Go with --settle, even θ₀'s search beats a random
player, which fills its own eyes. Colours alternate (black in the first half of each match); a draw scores ½.
Results are appended to benchmarks/out/alphazero_vs_initial.jsonl. Never run in CI.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

OUT = Path(__file__).resolve().parent / "out" / "alphazero_vs_initial.jsonl"


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="a recipes.alphazero run directory (its config.json and checkpoint.pt)")
    p.add_argument("--games", type=int, default=32, help="games per match, colours alternating (default 32)")
    p.add_argument("--simulations", type=int, default=0, help="MCTS simulations per move (0: the run's own)")
    p.add_argument("--seed", type=int, default=1, help="seed of the matches' move choices (default 1)")
    p.add_argument("--out", default=str(OUT), help=f"JSON lines file the result is appended to (default {OUT})")
    args = p.parse_args(argv)
    if not (Path(args.run_dir) / "config.json").is_file():
        p.error(f"{args.run_dir} is not a run directory of recipes.alphazero (no config.json)")
    from recipes.common.config import configure_process, saved_options

    configure_process()
    from modules.az_network import network_evaluator, read_network
    from modules.players import random_player
    from recipes import alphazero

    cfg = alphazero.Config(**saved_options(alphazero.Config, args.run_dir))
    torch.manual_seed(cfg.seed)
    initial = alphazero.make_network(cfg).eval()
    final = read_network(args.run_dir, cfg.board_size).eval()
    sims = args.simulations or cfg.num_simulations
    rng = np.random.default_rng(args.seed)

    def player(net, settle):
        return alphazero.eval_player(dataclasses.replace(cfg, settle=settle), network_evaluator(net), sims)

    def score(me, opponent) -> float:
        return float(alphazero.match_scores(cfg, me, opponent, args.games, rng).mean())

    matches = [("final vs initial", player(final, cfg.settle), player(initial, cfg.settle)),
               ("initial vs random", player(initial, cfg.settle), random_player),
               ("final vs random", player(final, cfg.settle), random_player)]
    if cfg.env == "go" and cfg.settle:
        matches.append(("final without --settle vs random", player(final, False), random_player))
    row = dict(run_dir=str(args.run_dir), env=cfg.env, board_size=cfg.board_size, games=args.games,
               simulations=sims, settle=cfg.settle)
    for name, me, opponent in matches:
        t = time.perf_counter()
        row[name] = score(me, opponent)
        print(f"{name}: {row[name]:.3f} of {args.games} games ({time.perf_counter() - t:.0f} s)", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        f.write(json.dumps(row) + "\n")
    return row


if __name__ == "__main__":
    main()
