"""Distributed PPO (recipes/distributed_ppo.py) against the single-process recipe (recipes/ppo.py) with the same
total envs, side by side in one run, and a projection of frames/s to more actors.

    .venv/bin/python -m benchmarks.distributed_scaling                       # HalfCheetah-v5, 100k frames each
    .venv/bin/python -m benchmarks.distributed_scaling --frames 1000000 --eval-every 50000   # wall time to 3,000
    .venv/bin/python -m benchmarks.distributed_scaling --env CartPole-v1 --frames 20480 --quick

Sides, one after the other in one process (the order rotating with the repeat, so a change in load hits all):
* ``ppo``: recipes.ppo with num_envs = A·E envs in one process (A·E = the largest actor count × envs per actor);
* ``ray×A`` for A in --actors: recipes.distributed_ppo with A actors × E envs (A·E envs in all), local Ray;
* ``ray×A/kK`` for K > 1 in --learners: the largest A with K data-parallel learners (``--num-learners K``).
Every side has the same hyperparameters otherwise (ppo.Config for the env; MuJoCo: ppo.CPU_MUJOCO), so the batch
per update differs only where the total envs do.

Printed per side: env frames/s (over the run, evaluations and Ray start-up included), wall time, final evaluation,
the frames and the wall time (the run's own clock, summary.json's eval_wall_s) to the first evaluation at --target
or above (HalfCheetah-v5 3,000, CartPole-v1 475), and for the Ray sides the learner's update time per iteration,
the time the learner waited for the rollouts, and the broadcast of θ (put + the slowest actor's fetch).

Projection (Amdahl; a projection, not a measurement): one iteration with A actors, each
on its own core, takes t(A) = t_roll + A·(t_learn,1 + t_bcast,1) — the rollout (T steps of E envs) runs in parallel,
the learner's update grows with the batch (A·E·T frames) and the broadcast with the actors — so frames/s(A) =
A·E·T / t(A), bounded by E·T / (t_learn,1 + t_bcast,1) however many actors. The per-actor learner and broadcast
costs come from the largest Ray side measured, t_roll from its actors' own collection rate.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import torch

from benchmarks.common import RESULTS, ROOT, append_rows, command_line

OUT = RESULTS  # rows appended to distributed_scaling_<env>.jsonl here
RUNS = ROOT / "benchmarks" / "out" / "distributed_scaling" / "runs"


TARGETS = {"HalfCheetah-v5": 3000.0, "CartPole-v1": 475.0}


def to_target(summary: dict, target: float | None) -> tuple[int | None, float | None]:
    """Frames and wall seconds at the first evaluation whose mean return reaches ``target`` (None, None if none)."""
    for (frames, ret), wall in zip(summary["eval_history"], summary["eval_wall_s"]) if target is not None else ():
        if ret >= target:
            return frames, wall
    return None, None


def run_side(name: str, env: str, frames: int, actors: int, envs_per_actor: int, seed: int, quick: bool,
             eval_every: int | None = None, target: float | None = None, learners: int = 1) -> dict:
    from recipes import distributed_ppo, ppo

    common = dict(env=env, seed=seed, total_frames=frames, logger="none", quiet=True,
                  run_dir=str(RUNS / f"{name.replace('/', '-')}-seed{seed}"),
                  eval_every=eval_every or (frames // 2 if quick else frames // 4),
                  eval_episodes=2 if quick else 10, checkpoint_every=frames)
    t0 = time.perf_counter()
    if name == "ppo":
        s = ppo.train(ppo.Config(num_envs=actors * envs_per_actor, **common))
    else:
        s = distributed_ppo.train(distributed_ppo.Config(num_actors=actors, envs_per_actor=envs_per_actor,
                                                         num_learners=learners, **common))
    wall = time.perf_counter() - t0
    row = {"side": name, "env": env, "seed": seed, "frames": s["frames"], "wall_s": round(wall, 1),
           "sps": round(s["frames"] / wall, 1), "final": s["final_eval_return"], "best": s["best_eval_return"],
           "load": os.getloadavg()}
    row["target"] = target
    row["frames_to_target"], row["wall_to_target_s"] = to_target(s, target)
    if name != "ppo":
        row.update({k: s[k] for k in ("learner_update_ms", "rollout_wait_ms", "broadcast_put_ms",
                                      "broadcast_fetch_ms", "actors")})
        row["num_actors"], row["num_learners"] = actors, learners
    return row


def side_names(actors: list[int], learners: list[int]) -> list[str]:
    """ppo, ray×A for each actor count, ray×A_max/kK for each learner count K > 1."""
    return ["ppo", *[f"ray×{a}" for a in actors], *[f"ray×{max(actors)}/k{k}" for k in learners if k > 1]]


def side_shape(name: str, biggest: int) -> tuple[int, int]:
    """(actors, learners) of a side name (ppo: the largest actor count's envs in one process)."""
    if name == "ppo":
        return biggest, 1
    actors, _, k = name.removeprefix("ray×").partition("/k")
    return int(actors), int(k or 1)


def project(row: dict, envs_per_actor: int, rollout_len: int, counts=(1, 2, 4, 16, 64)) -> dict:
    """frames/s at A actors from one measured Ray side (see the module docstring)."""
    a = row["num_actors"]
    learn_1 = row["learner_update_ms"] / 1e3 / a
    bcast_1 = (row["broadcast_put_ms"] + row["broadcast_fetch_ms"]) / 1e3 / a
    roll_sps = min(x["collect_sps"] for x in row["actors"])  # one actor's env frames/s while collecting
    t_roll = envs_per_actor * rollout_len / roll_sps
    return {n: round(n * envs_per_actor * rollout_len / (t_roll + n * (learn_1 + bcast_1)), 1) for n in counts}


def result_file(env: str) -> Path:
    """docs/results/distributed_scaling_<env>.jsonl, e.g. distributed_scaling_halfcheetah.jsonl for HalfCheetah-v5."""
    return OUT / f"distributed_scaling_{env.split('/')[-1].split('-v')[0].lower()}.jsonl"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="HalfCheetah-v5")
    p.add_argument("--frames", type=int, default=100_352, help="env frames per side (whole batches)")
    p.add_argument("--actors", type=int, nargs="+", default=[1, 2], help="actor counts of the Ray sides")
    p.add_argument("--envs-per-actor", type=int, default=32)
    p.add_argument("--learners", type=int, nargs="+", default=[1], help="learner counts (--num-learners) of the "
                   "largest Ray side; each K > 1 adds a side")
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--quick", action="store_true", help="2 evaluation episodes, 2 evaluations: a smoke check")
    p.add_argument("--eval-every", type=int, default=None, help="frames between evaluations (default: a quarter "
                   "of --frames)")
    p.add_argument("--target", type=float, default=None, help="the return whose first evaluation at or above it "
                   "times a side (default: HalfCheetah-v5 3000, CartPole-v1 475)")
    args = p.parse_args(argv)
    target = args.target if args.target is not None else TARGETS.get(args.env)
    torch.set_num_threads(1)
    from recipes import ppo

    rollout_len = ppo.Config(env=args.env).rollout_len
    biggest = max(args.actors)
    rows = []
    sides = side_names(args.actors, args.learners)
    for rep in range(args.repeats):
        for name in sides[rep % len(sides):] + sides[:rep % len(sides)]:
            actors, learners = side_shape(name, biggest)
            envs = args.envs_per_actor * (biggest // actors) if name != "ppo" else args.envs_per_actor
            row = run_side(name, args.env, args.frames, actors, envs, rep, args.quick, args.eval_every, target,
                           learners)
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "actors"}), flush=True)
    append_rows(result_file(args.env), rows, command_line("benchmarks.distributed_scaling", argv))
    print(f"\n{'side':<10} {'frames/s':>9} {'wall s':>8} {'final':>8} {'best':>8} {'to ' + str(target):>16} "
          f"{'learner ms':>11} {'wait ms':>8} {'bcast ms':>9}")
    for r in rows:
        extra = (f"{r['learner_update_ms']:>11.1f} {r['rollout_wait_ms']:>8.1f} "
                 f"{r['broadcast_put_ms'] + r['broadcast_fetch_ms']:>9.2f}") if "num_actors" in r else ""
        reach = (f"{r['wall_to_target_s']:.0f} s, {r['frames_to_target']:,}" if r["frames_to_target"]
                 else "not reached")
        print(f"{r['side']:<10} {r['sps']:>9.1f} {r['wall_s']:>8.1f} {r['final']:>8.1f} {r['best']:>8.1f} {reach:>16} "
              f"{extra}")
    ray_rows = [r for r in rows if r.get("num_actors") == biggest and r["num_learners"] == 1]
    if ray_rows:
        envs = args.envs_per_actor
        print(f"\nprojection (Amdahl, from ray×{biggest}; {envs} envs × {rollout_len} steps per actor), frames/s:",
              project(ray_rows[-1], envs, rollout_len))


if __name__ == "__main__":
    main()
