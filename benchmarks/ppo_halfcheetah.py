"""The headline continuous-control benchmark: PPO (recipes/ppo.py, CPU settings) on HalfCheetah-v5 for 1M steps.

    .venv/bin/python -m benchmarks.ppo_halfcheetah                  # 1M steps, seed 0
    .venv/bin/python -m benchmarks.ppo_halfcheetah --seeds 0 1 2    # several seeds, one after the other
    .venv/bin/python -m benchmarks.ppo_halfcheetah --frames 20000   # a short check

Prints, per seed, the evaluation return (10 deterministic episodes, training observation statistics frozen)
every 50k steps, the final and best evaluation returns, the mean training-episode return of the last 50k
steps, wall time and steps per second, beside peers' 1M-step results (CleanRL PPO v4 1,442.6; Tianshou and
RL Zoo PPO v3 about 5,800). Runs are written to benchmarks/out/ppo_halfcheetah/seed<k>; the summary goes to
docs/results/ppo_halfcheetah.json. Never run in CI (it takes many minutes).
"""

from __future__ import annotations

import argparse
import platform
import statistics
from pathlib import Path

from benchmarks.common import SCRATCH, command_line, default_out, write_results
from recipes.common.config import configure_process
from recipes import ppo

PEERS = {"CleanRL ppo_continuous_action (v4)": 1442.6, "Tianshou PPO (v3)": 5783.9, "RL Zoo PPO (v3)": 5819.1}
GOAL = 3000.0


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=1_000_000, help="training steps per seed (default 1M)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds to run, one after the other")
    p.add_argument("--eval-every", type=int, default=50_000, help="evaluate every this many steps")
    p.add_argument("--out", default=str(default_out("ppo_halfcheetah.json")), help="where the JSON summary goes")
    args = p.parse_args(argv)
    configure_process()  # one torch thread, headless MuJoCo, quiet TorchRL logs (as the CLI entry)
    out = Path(args.out)
    rows = []
    for seed in args.seeds:
        run_dir = SCRATCH / "ppo_halfcheetah" / f"seed{seed}"
        s = ppo.train(ppo.Config(env="HalfCheetah-v5", seed=seed, total_frames=args.frames,
                                 eval_every=args.eval_every, run_dir=str(run_dir), logger="csv", quiet=True))
        rows.append(dict(seed=seed, final_eval=s["final_eval_return"], best_eval=s["best_eval_return"],
                         final_train=s["final_train_return"], wall_s=s["wall_time_s"], sps=s["sps"],
                         eval_history=s["eval_history"]))
        print(f"seed {seed}: " + "  ".join(f"{f // 1000}k:{r:.0f}" for f, r in s["eval_history"]))
    print(f"\nPPO on HalfCheetah-v5, {args.frames:,} steps, CPU settings ({platform.processor() or 'cpu'}, 1 thread)")
    print(f"{'seed':>4} | {'final eval':>10} | {'best eval':>9} | {'train (last)':>12} | {'wall (min)':>10} "
          f"| {'SPS':>6}")
    for r in rows:
        train = f"{r['final_train']:.1f}" if r["final_train"] is not None else "-"
        print(f"{r['seed']:>4} | {r['final_eval']:>10.1f} | {r['best_eval']:>9.1f} | {train:>12} | "
              f"{r['wall_s'] / 60:>10.1f} | {r['sps']:>6.0f}")
    median = statistics.median(r["final_eval"] for r in rows)
    print(f"median final eval {median:.1f} (goal > {GOAL:.0f}); peers at 1M: "
          + ", ".join(f"{k} {v:,.1f}" for k, v in PEERS.items()))
    result = dict(frames=args.frames, rows=rows, median_final_eval=median, goal=GOAL, peers=PEERS)
    write_results(out, result, command_line("benchmarks.ppo_halfcheetah", argv))
    return result


if __name__ == "__main__":
    main()
