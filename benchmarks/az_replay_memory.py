"""Resident memory of AlphaZero's replay (chapter 14) at 1,000,000 Go 9×9 positions: goal < 2 GB.

    .venv/bin/python -m benchmarks.az_replay_memory                      # 1M positions of Go 9×9
    .venv/bin/python -m benchmarks.az_replay_memory --positions 50000    # quick look

Fills ``position_buffer`` (modules/az_data.py) with positions of real random Go games (stones of the last 8
boards as int8, π as float16, z; the 17 float planes are built only for a sampled batch), in chunks, then samples
and augments a batch of 1024 (the book's Go batch) and times it. Prints the process's resident memory before the
buffer and at its peak (VmRSS/VmHWM from /proc/self/status), and PASS/FAIL for the goal: the peak RSS of the whole
process below 2 GB (2e9 bytes). Results also go to docs/results/az_replay_memory.json.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.atari_replay_memory import gb, proc_status
from benchmarks.common import RESULTS, command_line, write_results
from envs.board import Go
from modules.az_data import augment, position_buffer, positions
from recipes.common.config import configure_process

GOAL_BYTES = 2e9
DEFAULT_OUT = RESULTS / "az_replay_memory.json"


def random_positions(game: Go, rng: np.random.Generator, count: int):
    """``count`` positions from random games of ``game``'s batch (restarted when they end)."""
    N, A = game.size, game.num_actions
    chunks = []
    while sum(len(c["z"]) for c in chunks) < count:
        if game.done.all():
            game.reset()
        live = np.flatnonzero(~game.done)
        c = game.to_play[live]
        pi = rng.dirichlet(np.full(A, 0.3), len(live))
        chunks.append({"stones": (game.history[live] * c[:, None, None]).reshape(len(live), -1, N, N),
                       "black_to_play": c == 1, "pi": pi, "z": rng.choice([-1.0, 1.0], len(live))})
        game.step(game.random_actions(rng), where=~game.done)
    cat = {k: np.concatenate([ch[k] for ch in chunks])[:count] for k in chunks[0]}
    return positions(cat["stones"], cat["black_to_play"], cat["pi"], cat["z"])


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--positions", type=int, default=1_000_000, help="replay capacity, filled (default 1M)")
    parser.add_argument("--board-size", type=int, default=9, help="Go board size (default 9)")
    parser.add_argument("--chunk", type=int, default=50_000, help="positions written per extend (default 50k)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="where the JSON result goes")
    args = parser.parse_args(argv)
    configure_process()
    rng = np.random.default_rng(0)
    game = Go(256, args.board_size, max_moves=2 * args.board_size ** 2)
    before = proc_status()
    buffer = position_buffer(args.positions, 1024)
    t0 = time.perf_counter()
    written = 0
    while written < args.positions:
        n = min(args.chunk, args.positions - written)
        buffer.extend(random_positions(game, rng, n))
        written += n
    fill_s = time.perf_counter() - t0
    times = []
    for _ in range(10):
        t = time.perf_counter()
        batch = augment(buffer.sample(), args.board_size)
        times.append(time.perf_counter() - t)
    after = proc_status()
    per_position = sum(v.element_size() * v[0].numel() for v in buffer[:1].values())
    result = {"positions": len(buffer), "board_size": args.board_size, "bytes_per_position": per_position,
              "rss_before": before["VmRSS"], "peak_rss": after["VmHWM"], "buffer_rss": after["VmHWM"] - before["VmRSS"],
              "fill_s": round(fill_s, 1), "sample_augment_1024_ms": round(1e3 * float(np.median(times)), 2),
              "observation_shape": list(batch["observation"].shape), "goal_bytes": GOAL_BYTES,
              "pass": after["VmHWM"] < GOAL_BYTES, "torch": torch.__version__}
    print(f"{len(buffer):,} positions of Go {args.board_size}x{args.board_size}, {per_position} bytes each: process "
          f"RSS {gb(before['VmRSS'])} before the buffer, peak {gb(after['VmHWM'])} "
          f"(buffer {gb(result['buffer_rss'])}); sample + 8-symmetry augment of 1024: "
          f"{result['sample_augment_1024_ms']} ms; filled in {fill_s:.0f} s")
    print(f"{'PASS' if result['pass'] else 'FAIL'}: peak RSS of the whole process "
          f"{'<' if result['pass'] else '>='} {gb(GOAL_BYTES)}")
    write_results(args.out, result, command_line("benchmarks.az_replay_memory", argv))
    return result


if __name__ == "__main__":
    main()
