"""What a default run ends with: the final evaluation of each learning recipe of Parts II-III, seed by seed.

    .venv/bin/python -m benchmarks.final_returns                          # every recipe, seeds 0-4 (hours here)
    .venv/bin/python -m benchmarks.final_returns dqn ppo --seeds 0 1 2    # some recipes
    .venv/bin/python -m benchmarks.final_returns dqn --set loss=l2 --tag l2    # an ablation: one option changed
    .venv/bin/python -m benchmarks.final_returns --report                 # the tables of everything measured

Each run is the recipe's defaults (``Config(seed=k)``, plus ``--set`` options) on the env of each task below, to
the recipe's own budget. A run's final evaluation (``final_eval_return``: the mean of 10 deterministic episodes of
the network the run ends with) is what a user gets; it counts as solved at the task's threshold. The best and the
mean of the last three evaluations are printed beside it. Results go, one JSON line per run, to
docs/results/final_returns/<recipe>@<env>[-<tag>].jsonl (appended, so two processes can share the seeds; the run
directories under benchmarks/out/final_returns/); --report reads them all, and benchmarks.tables makes the
README's table from them (where a task has none yet, from docs/results/final_returns.json). Never run in CI.
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import time
from pathlib import Path

from benchmarks.common import RESULTS, SCRATCH, append_rows, loadavg, log, parse_value
from recipes.common.solved import threshold  # the return at which a task counts as solved

OUT = RESULTS / "final_returns"
RUNS = SCRATCH / "final_returns" / "runs"

# (recipe, env) pairs measured: every learning recipe of Parts II-III on its default env, and PPO on both.
TASKS = [("linear_q", "CartPole-v1"), ("linear_mc", "CartPole-v1"),
         ("dqn", "CartPole-v1"), ("double_dqn", "CartPole-v1"), ("prioritized_dqn", "CartPole-v1"),
         ("dueling_dqn", "CartPole-v1"),
         ("reinforce", "CartPole-v1"), ("reinforce_baseline", "CartPole-v1"), ("actor_critic", "CartPole-v1"),
         ("ppo", "CartPole-v1"), ("actor_critic_continuous", "InvertedPendulum-v5"), ("distributed_ppo", "CartPole-v1"),
         ("ppo", "InvertedPendulum-v5")]


def result_file(recipe: str, env: str, tag: str | None) -> Path:
    return OUT / f"{recipe}@{env}{'-' + tag if tag else ''}.jsonl"


def run_one(recipe: str, env: str, seed: int, options: dict, run_root: Path) -> dict:
    m = importlib.import_module(f"recipes.{recipe}")
    start = time.perf_counter()
    s = m.train(m.Config(env=env, seed=seed, run_dir=str(run_root / f"seed{seed}"), logger="none", quiet=True,
                         **options))
    return dict(recipe=recipe, env=env, seed=seed, options=options, frames=s["frames"],
                final=s["final_eval_return"], best=s["best_eval_return"], best_frames=s["best_eval_frames"],
                last3=s["mean_last3_eval_return"], train=s["final_train_return"],
                evals=[r for _, r in s["eval_history"]], wall_s=round(time.perf_counter() - start, 1),
                load=loadavg())


def report() -> None:
    for path in sorted(OUT.glob("*.jsonl")):
        rows = sorted((json.loads(line) for line in path.read_text().splitlines() if line.strip()),
                      key=lambda r: r["seed"])
        if not rows:
            continue
        target = threshold(rows[0]["recipe"], rows[0]["env"])
        solved = sum(r["final"] >= target for r in rows)
        finals = ", ".join(f"{r['final']:.0f}" for r in rows)
        bests = ", ".join(f"{r['best']:.0f}" for r in rows)
        last3 = ", ".join(f"{r['last3']:.0f}" for r in rows)
        print(f"{path.stem}: seeds {','.join(str(r['seed']) for r in rows)}; final {finals} "
              f"(solved {solved}/{len(rows)} at {target:.0f}; "
              f"median {statistics.median(r['final'] for r in rows):.0f}); "
              f"best {bests}; last-3 mean {last3}; "
              f"{statistics.median(r['wall_s'] for r in rows):.0f} s per run; options {rows[0]['options']}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recipes", nargs="*", help="recipes to run (default: every task); recipe@env picks one env")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="seeds, one run each (default 0-4)")
    p.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                   help="an option changed from the defaults, e.g. --set lr_anneal=false (repeatable)")
    p.add_argument("--tag", help="name of this variant in the result file (needed with --set)")
    p.add_argument("--report", action="store_true", help="print the tables of every result file and exit")
    args = p.parse_args(argv)
    if args.report:
        return report()
    if args.set and not args.tag:
        p.error("--set needs --tag, the name of the variant its results are filed under")
    from recipes.common.config import configure_process

    configure_process()
    options = dict(kv.split("=", 1) for kv in args.set)
    options = {k.replace("-", "_"): parse_value(v) for k, v in options.items()}
    tasks = TASKS
    if args.recipes:
        tasks = [(r, e) for r, e in TASKS if r in args.recipes or f"{r}@{e}" in args.recipes]
        unknown = set(args.recipes) - {r for r, _ in tasks} - {f"{r}@{e}" for r, e in tasks}
        if unknown:
            p.error(f"unknown task {sorted(unknown)}; one of {sorted({r for r, _ in TASKS})} or recipe@env")
    for recipe, env in tasks:
        for seed in args.seeds:
            path = result_file(recipe, env, args.tag)
            row = run_one(recipe, env, seed, options, RUNS / path.stem)
            command = f"python -m benchmarks.final_returns {recipe}@{env} --seeds {seed}" + "".join(
                f" --set {kv}" for kv in args.set) + (f" --tag {args.tag}" if args.tag else "")
            append_rows(path, [row], command)
            log(f"{path.stem} seed {seed}: final {row['final']:.1f}, best {row['best']:.1f}, "
                f"evals {[round(e) for e in row['evals']]}, {row['wall_s']:.0f} s")


if __name__ == "__main__":
    main()
