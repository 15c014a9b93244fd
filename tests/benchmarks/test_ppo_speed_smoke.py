"""Smoke test of benchmarks/ppo_speed.py: --quick runs in-process (both envs, both sides) and prints the tables
with finite numbers."""

import json
import math
import re

import gymnasium as gym
import pytest

from benchmarks import ppo_speed
from envs import gym_envs
from recipes import ppo
from recipes.common import learning

ENV_IDS = {"cartpole": "CartPole-v1", "halfcheetah": "HalfCheetah-v5"}


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def table_after(lines: list[str], title: str, header: str) -> list[list[str]]:
    """The rows of the first table starting with ``header`` after the line starting with ``title``."""
    start = next(i for i, line in enumerate(lines) if line.startswith(title))
    head = next(i for i in range(start, len(lines)) if lines[i].startswith(header))
    rows = []
    for line in lines[head + 2:]:
        if not line.startswith("|"):
            break
        rows.append(cells(line))
    return rows


def number(cell: str) -> float:
    return float(cell.split()[0].rstrip("×"))


def test_quick_prints_tables_with_finite_numbers(tmp_path, capsys):
    patched = [(learning.Trainer, n) for n in ("batches", "_evaluate", "save", "plot")] + [
        (ppo, "estimate"), (gym.vector.SyncVectorEnv, "step"), (gym_envs, "ClipTransform")]
    before = [getattr(obj, name) for obj, name in patched]
    out = tmp_path / "ppo_speed.json"
    result = ppo_speed.main(["--quick", "--out", str(out)])
    printed = capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads(json.dumps(result, default=str))
    assert [getattr(obj, name) for obj, name in patched] == before  # the timers and the shim are removed again

    lines = printed.splitlines()
    labels = [result["labels"][s] for s in ppo_speed.SIDES]
    for key, env_id in ENV_IDS.items():
        rows = table_after(lines, f"### PPO on {env_id}", "| implementation | SPS")
        assert [r[0] for r in rows] == [*labels, "ratio ours / plain"]
        for r in rows[:2]:
            sps, sps_excl_eval, wall = (number(r[i]) for i in (1, 2, 3))
            assert 0 < sps <= sps_excl_eval and wall > 0
            final_eval = number(r[7] if key == "cartpole" else r[4])
            assert math.isfinite(final_eval)
        assert all(number(c) > 0 for c in rows[2][1:4])  # the SPS, SPS excl. eval and wall ratios
        split = table_after(lines, f"Where the wall time goes on {env_id}", "| implementation | collect")
        assert [r[0] for r in split] == labels
        for r in split:
            vals = [number(c) for c in r[1:]]
            assert all(math.isfinite(v) and v >= 0 for v in vals) and vals[-1] > 0

        cfg = ppo_speed.configs(ppo_speed.parse_args(["--quick"]))[key]
        assert result["settings"]["configs"][key]["total_frames"] == cfg.total_frames == 2 * cfg.frames_per_batch
        for side in ppo_speed.SIDES:
            runs = result["runs"][key][side]
            assert len(runs) == 1
            run = runs[0]
            assert run["frames"] == cfg.total_frames and run["updates"] > 0
            assert run["eval_history"] and run["eval_history"][-1][0] == run["frames"]
            assert all(math.isfinite(r) for _, r in run["eval_history"])
            assert math.isfinite(run["sps"]) and run["sps"] > 0
            assert all(t >= 0 for t in run["timers"].values())
            parts = sum(v for k, v in run["timers"].items() if k != "env_step")
            assert parts <= run["wall_s"] * 1.05 and run["timers"]["env_step"] <= run["timers"]["collect"]
            s = result["summary"][key][side]
            assert math.isfinite(s["sps"]) and math.isfinite(s["final_eval_return"])
        assert math.isfinite(result["ratios"][key]["sps"])
    # the sides got the recipe's hyperparameters (only the budget differs)
    hc = result["settings"]["configs"]["halfcheetah"]
    for name, value in ppo.CPU_MUJOCO.items():
        if name not in ("total_frames", "eval_every"):
            assert hc[name] == value, name
    assert re.search(r"loadavg at start [\d.]+ [\d.]+ [\d.]+, at end", printed)


def test_budget_equal_to_a_config_default_is_refused():
    """ppo.train would replace a HalfCheetah budget equal to the Config default (200k) by CPU_MUJOCO's."""
    with pytest.raises(ValueError, match="total_frames"):
        ppo_speed.recipe_config("HalfCheetah-v5", total_frames=ppo.Config().total_frames)
    assert ppo_speed.recipe_config("HalfCheetah-v5", total_frames=100_000).total_frames == 100_000


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        ppo_speed.parse_args(["--help"])
    text = capsys.readouterr().out
    for option in ("--envs", "--seeds", "--halfcheetah-seeds", "--first-seed", "--cartpole-frames",
                   "--halfcheetah-frames", "--target", "--quick", "--out"):
        assert option in text
