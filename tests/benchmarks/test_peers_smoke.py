"""Smoke test of benchmarks/peers.py: --quick on both CartPole tasks, 1 seed (four fresh processes, ~40 s): the
JSON holds both sides with finite numbers and the tables are printed. Skipped without stable-baselines3."""

import json
import math
import re

import pytest

from benchmarks import peers

QUICK_TASKS = ["dqn-cartpole", "ppo-cartpole"]


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def test_quick_cartpole_tasks_write_both_sides_with_finite_numbers(tmp_path, capsys):
    pytest.importorskip("stable_baselines3", reason="optional: .venv/bin/python -m pip install --no-deps "
                                                    "stable-baselines3==2.9.2 (or pip install -e .[peers])")
    out = tmp_path / "peers.json"
    result = peers.main(["--quick", "--tasks", *QUICK_TASKS, "--seeds", "1", "--out", str(out)])
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data == json.loads(json.dumps(result, default=str))
    assert data["settings"]["source"]["commit"] is not None and data["settings"]["quick"] is True
    assert re.fullmatch(r"[\d.]+ [\d.]+ [\d.]+", data["settings"]["loadavg_start"])

    for task in QUICK_TASKS:
        assert set(data["runs"][task]) == {"ours", "sb3"}
        for side in ("ours", "sb3"):
            runs = data["runs"][task][side]
            assert len(runs) == 1
            r = runs[0]
            assert r["seed"] == 0 and r["frames"] >= r["budget"] == peers.TASKS[task]["quick"]["frames"]
            for key in ("wall_s", "sps", "sps_excl_eval", "eval_s", "launch_to_child_s", "startup_s", "train_s",
                        "final_eval_return", "best_eval_return", "load_1min_before", "load_1min_after"):
                assert finite(r[key]), (task, side, key, r[key])
            assert r["updates"] > 0 and r["sps"] > 0 and r["eval_s"] > 0
            # the start-up, the evaluations and training all fit in the whole-process wall time
            assert 0 <= r["launch_to_child_s"] < r["startup_s"] < r["wall_s"] and r["train_s"] < r["wall_s"]
            assert r["eval_history"] and r["eval_history"][-1][0] == r["frames"]  # an evaluation at the end
            assert r["final_eval_return"] == r["eval_history"][-1][1]
            assert r["best_eval_return"] == max(ret for _, ret in r["eval_history"])
            stamps = r["eval_stamps"]
            assert [(s["frames"], s["ret"]) for s in stamps] == [tuple(h) for h in r["eval_history"]]
            walls = [s["wall_s"] for s in stamps]
            assert walls == sorted(walls) and r["startup_s"] < walls[0] and walls[-1] <= r["wall_s"]
            assert all(s["ret"] < 475 for s in stamps) == (r["wall_s_to_target"] is None)
        summary = data["summary"][task]
        for side in ("ours", "sb3"):
            assert finite(summary[side]["sps"]) and finite(summary[side]["final_eval_return"])
        assert finite(summary["ratios"]["sps"]) and finite(summary["ratios"]["wall_s"])

    # the tables: one per task, both sides, the ratio row and CleanRL's line, and a verdict per goal
    lines = printed.splitlines()
    for task in QUICK_TASKS:
        title = next(i for i, line in enumerate(lines) if line.startswith(f"### {peers.TASKS[task]['title']}"))
        rows = [cells(line) for line in lines[title + 4:title + 8]]
        assert [r[0] for r in rows[:3]] == [peers.LABELS["ours"], peers.LABELS["sb3"],
                                            "ratio ours / SB3 (median of per-seed ratios)"]
        assert rows[3][0].startswith("CleanRL: not run")
        for r in rows[:2]:
            assert float(r[6]) > 0 and float(r[8]) > 0  # SPS, wall s
    verdicts = {g["task"]: g["verdict"] for g in data["goals"]}
    assert verdicts["dqn-cartpole"] in ("PASS", "FAIL") and verdicts["ppo-cartpole"] in ("PASS", "FAIL")
    assert verdicts["ppo-halfcheetah"] == "not measured"
    assert "CleanRL: not run" in printed and re.search(r"loadavg at start [\d.]+ [\d.]+ [\d.]+, at end", printed)


def test_without_sb3_one_line_says_how_to_install_and_exit_2(monkeypatch, capsys, tmp_path):
    real = peers.importlib.util.find_spec
    monkeypatch.setattr(peers.importlib.util, "find_spec",
                        lambda name, *a: None if name == "stable_baselines3" else real(name, *a))
    with pytest.raises(SystemExit) as e:
        peers.main(["--quick", "--out", str(tmp_path / "x.json")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install --no-deps stable-baselines3==2.9.2" in err[0] and ".[peers]" in err[0]
    assert not (tmp_path / "x.json").exists()


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        peers.parse_args(["--help"])
    text = capsys.readouterr().out
    for option in ("--tasks", "--seeds", "--quick", "--out", *peers.TASKS, "CleanRL"):
        assert option in text


def test_our_budgets_are_the_recipes_defaults():
    """The tasks' budgets for ours are what ``python -m recipes.<recipe>`` runs by default (HalfCheetah: 1M)."""
    from recipes import dqn, ppo

    assert peers.TASKS["dqn-cartpole"]["ours"]["frames"] == dqn.Config().total_frames
    assert peers.TASKS["ppo-cartpole"]["ours"]["frames"] == ppo.Config().total_frames
    assert peers.TASKS["ppo-halfcheetah"]["ours"]["frames"] == ppo.Config(env="HalfCheetah-v5").total_frames
    assert peers.TASKS["ppo-halfcheetah"]["eval_every"] == ppo.Config(env="HalfCheetah-v5").eval_every
    assert peers.TASKS["dqn-cartpole"]["eval_every"] == dqn.Config().eval_every == 4000
    for task in peers.TASKS.values():
        assert task["sb3"]["hyperparams"]["n_timesteps"] > 0
