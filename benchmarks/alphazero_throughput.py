"""AlphaZero (recipes/alphazero.py) on this machine: self-play positions/s and learner steps/s with 1 and 2 actors,
side by side in one run.

    .venv/bin/python -m benchmarks.alphazero_throughput                         # Gomoku 9×9, CPU preset
    .venv/bin/python -m benchmarks.alphazero_throughput --env go --frames 4000
    .venv/bin/python -m benchmarks.alphazero_throughput --env gomoku --board-size 3 --win-length 3 --frames 3000

Each side is one run of the recipe with its preset for the game, --frames self-play positions, one evaluation at
the end (2 games, no GNU Go), local Ray; the sides alternate over --repeats. Printed per side: positions/s over
the run (Ray start-up and the evaluation included), each actor's own rate while playing, learner steps/s while
learning, and how long the learner waited for a round. Results are appended to
docs/results/alphazero_throughput.jsonl (the runs' directories under benchmarks/out/runs). Never run
in CI.
"""

from __future__ import annotations

import argparse
import time

from benchmarks.common import RESULTS, ROOT, append_rows, command_line

OUT = RESULTS / "alphazero_throughput.jsonl"
RUNS = ROOT / "benchmarks" / "out" / "runs"


def run_side(args, actors: int, repeat: int) -> dict:
    from recipes import alphazero

    cfg = alphazero.Config(env=args.env, board_size=args.board_size, win_length=args.win_length, num_actors=actors,
                           total_frames=args.frames, eval_every=args.frames, checkpoint_every=args.frames,
                           eval_games=2, gnugo_level=(-1,), seed=repeat, logger="none", quiet=True,
                           run_dir=str(RUNS
                                       / f"alphazero-{args.env}{args.board_size}-a{actors}-r{repeat}"))
    t0 = time.perf_counter()
    s = alphazero.train(cfg)
    wall = time.perf_counter() - t0
    return {"env": args.env, "board_size": cfg.board_size, "actors": actors, "repeat": repeat, "frames": s["frames"],
            "games": s["games"], "wall_s": round(wall, 1), "positions_per_s": round(s["frames"] / wall, 1),
            "actor_positions_per_s": [a["positions_per_s"] for a in s["actors"]],
            "learner_steps": s["learner_steps"], "learner_steps_per_s": s["learner_steps_per_s"],
            "round_wait_ms": s["round_wait_ms"], "net": f"{cfg.num_blocks}x{cfg.filters}",
            "simulations": cfg.num_simulations, "games_per_actor": cfg.games_per_actor, "batch_size": cfg.batch_size,
            }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="gomoku", choices=("gomoku", "go"), help="game (default gomoku)")
    parser.add_argument("--board-size", type=int, default=9, help="board size (default 9)")
    parser.add_argument("--win-length", type=int, default=5, help="gomoku: k in a row (default 5)")
    parser.add_argument("--frames", type=int, default=6000, help="self-play positions per side (default 6000)")
    parser.add_argument("--actors", type=int, nargs="+", default=[1, 2], help="actor counts (default 1 2)")
    parser.add_argument("--repeats", type=int, default=1, help="runs per side, alternating (default 1)")
    args = parser.parse_args(argv)
    from recipes.common.config import configure_process

    configure_process()
    rows = []
    command = command_line("benchmarks.alphazero_throughput", argv)
    for r in range(args.repeats):
        for a in args.actors if r % 2 == 0 else args.actors[::-1]:
            row = run_side(args, a, r)
            rows.append(row)
            append_rows(OUT, [row], command)
            print(f"{a} actor(s): {row['positions_per_s']:.0f} positions/s over {row['wall_s']:.0f} s "
                  f"(each actor while playing: {row['actor_positions_per_s']}), learner "
                  f"{row['learner_steps_per_s']} steps/s of {row['batch_size']}, waited {row['round_wait_ms']:.0f} ms "
                  f"per round", flush=True)
    return rows


if __name__ == "__main__":
    main()
