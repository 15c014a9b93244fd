"""Smoke test of benchmarks/distributed_scaling.py: the single-process side, one Ray actor and the same with two
data-parallel learners, on CartPole-v1 for a few batches; the table and the JSON lines hold every figure."""

import json
import sys

import pytest

from benchmarks import distributed_scaling


def test_to_target_is_the_first_evaluation_at_or_above_the_target():
    s = {"eval_history": [[1000, 200.0], [2000, 480.0], [3000, 500.0]], "eval_wall_s": [1.5, 3.0, 4.5]}
    assert distributed_scaling.to_target(s, 475.0) == (2000, 3.0)
    assert distributed_scaling.to_target(s, 501.0) == (None, None)


@pytest.mark.slow
def test_sides_with_one_and_two_learners_report_time_to_target(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(distributed_scaling, "OUT", tmp_path)
    monkeypatch.setattr(sys, "argv", ["distributed_scaling", "--env", "CartPole-v1", "--frames", "1024", "--quick",
                                      "--actors", "1", "--learners", "1", "2", "--envs-per-actor", "4",
                                      "--target", "5"])
    distributed_scaling.main()
    rows = [json.loads(line) for line in (tmp_path / "CartPole-v1.jsonl").read_text().splitlines()]
    assert [r["side"] for r in rows] == ["ppo", "ray×1", "ray×1/k2"]
    assert [r.get("num_learners") for r in rows] == [None, 1, 2]
    for r in rows:  # every CartPole episode scores ≥ 8, so the first evaluation reaches 5
        assert r["frames"] >= 1024 and r["sps"] > 0 and r["frames_to_target"] == 512
        assert 0 < r["wall_to_target_s"] <= r["wall_s"]
    out = capsys.readouterr().out
    assert "ray×1/k2" in out and "projection" in out
