"""Evaluation of a finished run: the trained policy of a deep recipe's run directory, optionally on video.

    python -m recipes.evaluate runs/ppo/2026-12-16_10-00-00                  # 10 deterministic episodes
    python -m recipes.evaluate runs/dqn/<timestamp> --episodes 50 --seed 7
    python -m recipes.evaluate runs/ppo/<timestamp> --save-video             # <run-dir>/videos/evaluate_seed<k>.mp4

The policy is rebuilt from the run's config.json and checkpoint.pt (recipes/common/load_policy.py), and acts as
the run's own evaluations do: greedily (DQN family) or with the most likely action / the Gaussian mean, on fresh
environments seeded by --seed, with the training observation statistics where the run normalised observations.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Literal
from pathlib import Path

import tyro

from envs.errors import ConfigError


@dataclass
class Config:
    run_dir: tyro.conf.Positional[str]
    """a run directory written by a deep recipe (it holds config.json and checkpoint.pt)"""
    episodes: int = 10
    """episodes to play, one per environment, all at once"""
    seed: int = 12345
    """seed of the evaluation episodes (the same seed gives the same episodes)"""
    save_video: bool = False
    """record the first episode to <run-dir>/videos/evaluate_seed<seed>.mp4"""
    which: Literal["last", "best"] = "last"
    """last: the network of checkpoint.pt (the end of the run); best: that of best.pt (its best evaluation)"""


def evaluate_run(cfg: Config) -> dict:
    """Mean, min and max return of ``cfg.episodes`` episodes of the run's policy; writes a video if asked."""
    from recipes.common.collector_source import evaluate
    from recipes.common.learning import write_video
    from recipes.common.load_policy import load_policy

    if cfg.episodes < 1:
        raise ConfigError("episodes", cfg.episodes, "must be an integer >= 1")
    if cfg.seed < 0:
        raise ConfigError("seed", cfg.seed, "must be an integer >= 0")
    policy, env, _ = load_policy(cfg.run_dir, cfg.which, episodes=cfg.episodes, render=cfg.save_video)
    frames, stats = [] if cfg.save_video else None, {}
    returns = evaluate(policy, env, cfg.episodes, seed=cfg.seed, video=frames, stats=stats)
    out = {"run_dir": cfg.run_dir, "recipe": json.loads((Path(cfg.run_dir) / "config.json").read_text())["recipe"],
           "which": cfg.which, "episodes": cfg.episodes, "seed": cfg.seed, "mean_return": sum(returns) / len(returns),
           "min_return": min(returns), "max_return": max(returns)}
    out.update({f"mean_{k}": float(v.mean()) for k, v in stats.items()})  # e.g. Montezuma's rooms visited
    if frames:
        fps = 15 if "pixels" in env.observation_spec.keys() else 30
        name = f"evaluate_seed{cfg.seed}.mp4" if cfg.which == "last" else f"evaluate_best_seed{cfg.seed}.mp4"
        out["video"] = str(write_video(Path(cfg.run_dir) / "videos" / name, frames, fps))
    return out


def main() -> None:
    from recipes.common.config import configure_process

    configure_process()
    cfg = tyro.cli(Config, description=__doc__)
    try:
        out = evaluate_run(cfg)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"{out['recipe']} ({out['which']} network) at {out['run_dir']}: mean return {out['mean_return']:.1f} "
          f"over {out['episodes']} episodes (min {out['min_return']:.1f}, max {out['max_return']:.1f}, "
          f"seed {out['seed']})"
          + "".join(f", {k.removeprefix('mean_').replace('_', ' ')} {v:.2f}" for k, v in out.items()
                    if k.startswith("mean_") and k != "mean_return"))
    if "video" in out:
        print(f"wrote {out['video']}")


if __name__ == "__main__":
    main()
