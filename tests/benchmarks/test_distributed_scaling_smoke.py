"""Smoke test of benchmarks/distributed_scaling.py: the single-process side and one Ray actor on CartPole-v1 for a
few batches; the table and the JSON lines hold every figure, the time to the target included."""

import json
import sys

import pytest

from benchmarks import distributed_scaling


def test_to_target_is_the_first_evaluation_at_or_above_the_target():
    s = {"eval_history": [[1000, 200.0], [2000, 480.0], [3000, 500.0]], "eval_wall_s": [1.5, 3.0, 4.5]}
    assert distributed_scaling.to_target(s, 475.0) == (2000, 3.0)
    assert distributed_scaling.to_target(s, 501.0) == (None, None)


def test_side_names_and_shapes():
    names = distributed_scaling.side_names([1, 2], [1, 2])
    assert names == ["ppo", "ray×1", "ray×2", "ray×2/k2"]
    assert [distributed_scaling.side_shape(n, 2) for n in names] == [(2, 1), (1, 1), (2, 1), (2, 2)]


@pytest.mark.slow
def test_a_ray_side_and_the_single_process_report_time_to_target(tmp_path, monkeypatch, capsys):
    """(The --num-learners sides pass num_learners through; their equivalence is tested in
    tests/recipes/test_distributed_ppo.py.)"""
    monkeypatch.setattr(distributed_scaling, "OUT", tmp_path)
    monkeypatch.setattr(distributed_scaling, "RUNS", tmp_path / "runs")
    monkeypatch.setattr(sys, "argv", ["distributed_scaling", "--env", "CartPole-v1", "--frames", "1024", "--quick",
                                      "--actors", "1", "--envs-per-actor", "4", "--target", "5"])
    distributed_scaling.main()
    rows = [json.loads(line) for line in (tmp_path / "distributed_scaling_cartpole.jsonl").read_text().splitlines()]
    assert [r["side"] for r in rows] == ["ppo", "ray×1"] and rows[1]["num_learners"] == 1
    assert all(r["command"].startswith("python -m benchmarks.distributed_scaling --env CartPole-v1") for r in rows)
    assert {"date", "commit", "machine"} <= set(rows[0])
    for r in rows:  # every CartPole episode scores ≥ 8, so the first evaluation reaches 5
        assert r["frames"] >= 1024 and r["sps"] > 0 and r["frames_to_target"] == 512
        assert 0 < r["wall_to_target_s"] <= r["wall_s"]
    out = capsys.readouterr().out
    assert "ray×1" in out and "projection" in out
