"""What curiosity buys (chapter 13): frames to solve DeepSea N×N for PPO and PPO + RND, seed by seed.

    .venv/bin/python -m benchmarks.deep_sea                                # N = 10, 16, 20, 30, seeds 0-2 (hours here)
    .venv/bin/python -m benchmarks.deep_sea --sizes 16 --seeds 0 1 2 --methods ppo_rnd
    .venv/bin/python -m benchmarks.deep_sea --report                       # the table and deep_sea.png

Methods, each at its recipe's defaults on ``--env deep-sea --size N`` with the same budget:
    ppo            recipes.ppo (plain PPO, its CPU defaults)
    ppo_rnd        recipes.ppo_rnd (PPO + RND, its CPU defaults)
    ppo_rnd_no_int recipes.ppo_rnd --c-int 0: the same agent, batch and schedule, the intrinsic advantage removed
A run is evaluated every 5,000 frames (10 deterministic episodes); "frames to solve" is the first evaluation at
≥ 0.9 (the optimal return is 0.99, any policy that misses the reward scores ≤ 0). The final evaluation is what a
user gets. The budget is ``--frames-per-size`` × N (default 20,000 × N). Results are appended, one JSON line per
run, to docs/results/deep_sea.jsonl (--report draws docs/images/deep_sea.png). Never run in CI.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from pathlib import Path

from benchmarks.common import RESULTS, ROOT, append_rows, command_line, fmt_range, loadavg, log

OUT = RESULTS / "deep_sea.jsonl"
PNG = ROOT / "docs" / "images" / "deep_sea.png"
SOLVED = 0.9
METHODS = {"ppo": ("ppo", {}), "ppo_rnd": ("ppo_rnd", {}), "ppo_rnd_no_int": ("ppo_rnd", {"c_int": 0.0})}


def run_one(method: str, size: int, seed: int, budget: int, run_root: Path) -> dict:
    recipe, options = METHODS[method]
    mod = importlib.import_module(f"recipes.{recipe}")
    cfg = mod.Config(env="deep-sea", size=size, seed=seed, total_frames=budget, eval_every=5_000, logger="none",
                     quiet=True, run_dir=str(run_root / f"{method}_N{size}_s{seed}"), **options)
    t0 = time.perf_counter()
    s = mod.train(cfg)
    solved = next((f for f, r in s["eval_history"] if r >= SOLVED), None)
    return {"method": method, "size": size, "seed": seed, "budget": budget, "frames_to_solve": solved,
            "final_eval_return": s["final_eval_return"], "best_eval_return": s["best_eval_return"],
            "wall_s": round(time.perf_counter() - t0, 1), "sps": s["sps"], "load": loadavg()}


def report(rows: list[dict]) -> str:
    lines = ["| N | method | solved (final ≥ 0.9) | frames to solve, median [min–max] | final eval per seed | budget |",
             "|---|---|---|---|---|---|"]
    for size in sorted({r["size"] for r in rows}):
        for method in METHODS:
            rs = sorted((r for r in rows if r["size"] == size and r["method"] == method), key=lambda r: r["seed"])
            if not rs:
                continue
            hit = [r["frames_to_solve"] for r in rs if r["frames_to_solve"] is not None]
            final_ok = sum(r["final_eval_return"] >= SOLVED for r in rs)
            frames = fmt_range([r["frames_to_solve"] for r in rs], ",.0f") if hit else "never"
            finals = ", ".join(f"{r['final_eval_return']:.2f}" for r in rs)
            lines.append(f"| {size} | {method} | {final_ok}/{len(rs)} | {frames} | {finals} | {rs[0]['budget']:,} |")
    return "\n".join(lines)


def plot(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for i, (method, marker) in enumerate(zip(METHODS, "os^")):
        rs = [r for r in rows if r["method"] == method]
        dx = 0.4 * (i - 1)  # side by side at each N
        solved = [(r["size"] + dx, r["frames_to_solve"]) for r in rs if r["frames_to_solve"] is not None]
        failed = [(r["size"] + dx, r["budget"]) for r in rs if r["frames_to_solve"] is None]
        if solved:
            ax.scatter(*zip(*solved), marker=marker, color=f"C{i}", label=f"{method}: solved")
        if failed:
            ax.scatter(*zip(*failed), marker="x", color=f"C{i}", label=f"{method}: not solved within the budget")
    ax.set(xlabel="DeepSea size N", ylabel="frames to solve (first eval ≥ 0.9)", yscale="log")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(PNG, dpi=120)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 16, 20, 30], help="DeepSea sizes N")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds of each (method, N)")
    p.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS), help="what to run")
    p.add_argument("--frames-per-size", type=int, default=20_000, help="budget per run: this × N frames")
    p.add_argument("--report", action="store_true", help="print the table of everything measured and write the PNG")
    args = p.parse_args(argv)
    if args.report:
        rows = [json.loads(line) for line in OUT.read_text().splitlines() if line.strip()]
        print(report(rows))
        plot(rows)
        print(f"wrote {PNG}")
        return
    from recipes.common.config import configure_process

    configure_process()
    command = command_line("benchmarks.deep_sea", argv)
    run_root = Path("runs/benchmarks/deep_sea")
    for size in args.sizes:
        for method in args.methods:
            for seed in args.seeds:
                row = run_one(method, size, seed, args.frames_per_size * size, run_root)
                log(f"{method} N={size} seed {seed}: solved at {row['frames_to_solve']}, final "
                    f"{row['final_eval_return']:.2f} ({row['wall_s']:.0f} s)")
                append_rows(OUT, [row], command)


if __name__ == "__main__":
    main()
