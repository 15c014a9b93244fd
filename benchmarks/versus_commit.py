"""This checkout against another commit's checkout, back to back on this machine: whole default runs and the
framework-overhead benchmark, each case run in both trees in turn (the order alternating with the repetition),
so that a change in the machine's load hits both alike.

    git worktree add /tmp/base 5801370                          # the commit to compare against, once
    .venv/bin/python -m benchmarks.versus_commit --base /tmp/base           # every case, 2 repetitions
    .venv/bin/python -m benchmarks.versus_commit --base /tmp/base --cases ppo_cartpole --reps 3
    .venv/bin/python -m benchmarks.versus_commit --base /tmp/base --quick   # smoke check, tiny budgets

Cases (``--cases``; each is one command line, run with this project's Python in each tree, ``--logger none
--quiet``, its wall time and final evaluation read from the run's summary.json):

* ppo_cartpole: ``python -m recipes.ppo`` (CartPole-v1, 100k frames);
* dqn_cartpole: ``python -m recipes.dqn`` (CartPole-v1, its default budget);
* ppo_halfcheetah: ``python -m recipes.ppo --env HalfCheetah-v5 --total-frames 100352`` (49 batches of 64 × 32);
* ppo_book: ``python -m recipes.ppo --preset book --total-frames 20000`` (one env, shared torso);
* overhead: ``python -m benchmarks.overhead`` (CartPole-v1, 8 envs) in each tree; its cases are paired by
  position within each section (a renamed case keeps its place), and each side's median per call is kept.

Reported: per case and side, the median [min–max] wall time over repetitions, this/base ratio of the medians, and
the final evaluation return (the same seed in both trees; equal where the change keeps runs bit-identical).
Results: a table on stdout and ``--out`` (JSON: command, date, both commits, machine, load averages, every
repetition; by default docs/results/versus_<base commit>.json, where benchmarks.tables reads it).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.common import default_out, fmt_range, loadavg, log, median, write_results

ROOT = Path(__file__).resolve().parents[1]
RUNS = {
    "ppo_cartpole": ["recipes.ppo"],
    "dqn_cartpole": ["recipes.dqn"],
    "ppo_halfcheetah": ["recipes.ppo", "--env", "HalfCheetah-v5", "--total-frames", "100352"],
    "ppo_book": ["recipes.ppo", "--preset", "book", "--total-frames", "20000"],
}
QUICK = {"ppo_cartpole": ["--total-frames", "4096", "--eval-every", "2048"],
         "dqn_cartpole": ["--total-frames", "2000", "--eval-every", "1000"],
         "ppo_halfcheetah": ["--total-frames", "4096", "--eval-every", "2048"],
         "ppo_book": ["--total-frames", "1024", "--eval-every", "512"]}
CASES = (*RUNS, "overhead")


def commit_of(tree: Path) -> str | None:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tree, capture_output=True, text=True)
    return out.stdout.strip() or None


def run_in(tree: Path, module_args: list[str], workdir: Path) -> dict:
    """One command in ``tree`` (its own code on PYTHONPATH); returns its summary.json or the overhead's JSON."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    if module_args[0] == "benchmarks.overhead":
        out = workdir / "overhead.json"
        cmd = [sys.executable, "-m", *module_args, "--out", str(out)]
    else:
        out = workdir / "run" / "summary.json"
        cmd = [sys.executable, "-m", *module_args, "--run-dir", str(workdir / "run"), "--logger", "none", "--quiet"]
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(module_args)} failed in {tree} (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    return json.loads(out.read_text())


def overhead_medians(result: dict) -> tuple[dict[str, float], dict[str, str]]:
    """'section #k' → median ms per call of the k-th case in that section (names differ between commits), and
    'section #k' → the case's name."""
    cases = [(f"{section} #{k}", name, rounds) for section, named in result["ms"].items()
             for k, (name, rounds) in enumerate(named.items())]
    return {key: median(rounds) for key, _, rounds in cases}, {key: name for key, name, _ in cases}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--base", required=True, type=Path, help="a checkout of the commit to compare against "
                   "(e.g. made by `git worktree add /tmp/base <commit>`)")
    p.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES, metavar="CASE",
                   help=f"which cases (default all: {', '.join(CASES)})")
    p.add_argument("--reps", type=int, default=2, help="repetitions of each case in each tree (default 2)")
    p.add_argument("--quick", action="store_true", help="tiny budgets: checks that the script runs, measures nothing")
    p.add_argument("--out", type=Path, default=None,
                   help="results JSON (default docs/results/versus_<base commit>.json; --quick: benchmarks/out/)")
    args = p.parse_args(argv)
    base = args.base.resolve()
    if not (base / "recipes" / "ppo.py").is_file():
        p.error(f"--base {args.base}: not a checkout of this project (no recipes/ppo.py there)")
    if args.reps < 1:
        p.error(f"--reps {args.reps}: must be at least 1")
    trees = {"this": ROOT, "base": base}
    record = dict(command=" ".join(["python -m benchmarks.versus_commit", *(sys.argv[1:] if argv is None else argv)]),
                  date=datetime.datetime.now().isoformat(timespec="seconds"),
                  commits={side: commit_of(t) for side, t in trees.items()}, quick=args.quick, load=[loadavg()],
                  cases={})
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            module_args = ["benchmarks.overhead"] if case == "overhead" else list(RUNS[case])
            if args.quick:
                module_args += ["--calls", "20", "--rounds", "1"] if case == "overhead" else QUICK[case]
            reps, names = {"this": [], "base": []}, {}
            for rep in range(args.reps):
                for side in (("this", "base") if rep % 2 == 0 else ("base", "this")):
                    log(f"{case}: {side} ({trees[side]}), repetition {rep + 1}/{args.reps}")
                    work = Path(tmp) / f"{case}-{side}-{rep}"
                    result = run_in(trees[side], module_args, work)
                    if case == "overhead":
                        ms, names[side] = overhead_medians(result)
                        reps[side].append(ms)
                    else:
                        reps[side].append(dict(wall_time_s=result["wall_time_s"], sps=result["sps"],
                                               final_eval=result.get("final_eval_return"),
                                               paths=result.get("paths")))
                    record["load"].append(loadavg())
            record["cases"][case] = dict(args=module_args, reps=reps, **({"names": names} if names else {}))
    out = args.out or default_out(f"versus_{record['commits']['base']}.json", args.quick)
    write_results(out, record)
    print_table(record)
    return record


def comparisons(record: dict) -> list[dict]:
    """One row per compared thing of a record: a whole run (its case name, its wall times in s, its final evaluations
    per side) or a piece of the overhead benchmark (section and this tree's case name, ms per call); ``this`` and
    ``base`` are the values over repetitions. Both this benchmark's table and benchmarks.tables' are made of these."""
    rows = []
    for case, data in record["cases"].items():
        reps = data["reps"]
        if case == "overhead":
            for key in reps["this"][0]:
                base = [r[key] for r in reps["base"] if key in r]
                if base:
                    rows.append(dict(case=case, label=f"{key.split(' (')[0]}: {data['names']['this'][key]}",
                                     unit="ms", this=[r[key] for r in reps["this"]], base=base, evals=None))
            continue
        rows.append(dict(case=case, label=case, args=data["args"], unit="s",
                         this=[r["wall_time_s"] for r in reps["this"]], base=[r["wall_time_s"] for r in reps["base"]],
                         evals={side: [r["final_eval"] for r in reps[side]] for side in ("this", "base")}))
    return rows


def print_table(record: dict) -> None:
    print(f"\nthis {record['commits']['this']} against base {record['commits']['base']}; "
          "median [min-max] over repetitions; ratio = this / base")
    print(f"{'case':<44} {'this':>22} {'base':>22} {'ratio':>6}   final eval (this | base)")
    for row in comparisons(record):
        spec = ".3f" if row["unit"] == "ms" else ".1f"
        evals = "" if row["evals"] is None else "   " + " | ".join(
            ",".join(f"{v:.1f}" for v in row["evals"][side]) for side in ("this", "base"))
        print(f"{row['label']:<44.44} {fmt_range(row['this'], spec) + ' ' + row['unit']:>22} "
              f"{fmt_range(row['base'], spec) + ' ' + row['unit']:>22} "
              f"{median(row['this']) / median(row['base']):>6.2f}{evals}")


if __name__ == "__main__":
    main()
