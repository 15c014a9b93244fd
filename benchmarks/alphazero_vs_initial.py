"""Did an AlphaZero run learn? Its final network against the untrained network θ₀ of the same options, and both
against a random player, with the run's own search settings (and without --settle, on Go).

    .venv/bin/python -m benchmarks.alphazero_vs_initial runs/alphazero/<timestamp>
    .venv/bin/python -m benchmarks.alphazero_vs_initial /tmp/go9 --games 64 --simulations 48

θ₀ is an untrained network of the run's sizes (``make_network``, initialised under the run's seed), a reference
that never drifts. It matters where random play is no measure: on Go with --settle, even θ₀'s search beats a random
player, which fills its own eyes. Colours alternate (black in the first half of each match); a draw scores ½.
The matches are recipes.alphazero.vs_initial; their scores are appended to docs/results/alphazero_vs_initial.jsonl.
Never run in CI.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmarks.common import RESULTS, append_rows, command_line

OUT = RESULTS / "alphazero_vs_initial.jsonl"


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
    from recipes.common.config import configure_process

    configure_process()
    from recipes import alphazero

    row = alphazero.vs_initial(args.run_dir, args.games, args.simulations, args.seed)
    append_rows(Path(args.out), [row], command_line("benchmarks.alphazero_vs_initial", argv))
    return row


if __name__ == "__main__":
    main()
