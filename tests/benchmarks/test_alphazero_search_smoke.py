"""Smoke test of benchmarks/alphazero_search.py: two variants, one seed each, a few seconds of tiny Gomoku runs
without the ladder; the rows hold each run's curve against training time and the report prints."""

import json

import pytest

from benchmarks import alphazero_search

pytest.importorskip("ray")


def test_options_parse_and_elo_at_a_training_time():
    assert alphazero_search.parse_sets(["num_simulations=16", "lr=0.01", "search=gumbel"]) == {
        "num_simulations": 16, "lr": 0.01, "search": "gumbel"}
    assert alphazero_search.parse_sets(["lr_milestones=20000,", "ladder=500,1000"]) == {
        "lr_milestones": (20000,), "ladder": (500, 1000)}
    curve = [{"train_s": 10.0, "anchored_elo": -300.0}, {"train_s": 20.0, "anchored_elo": -100.0}]
    assert alphazero_search.elo_at(curve, 5.0) is None
    assert alphazero_search.elo_at(curve, 15.0) == -300.0 and alphazero_search.elo_at(curve, 25.0) == -100.0
    with pytest.raises(SystemExit):
        alphazero_search.parse_sets(["num_simulations"])


@pytest.mark.slow  # two short recipe runs on a local Ray instance
def test_two_variants_side_by_side(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(alphazero_search, "SCRATCH", tmp_path)
    out = tmp_path / "rows.jsonl"
    tiny = ["num_actors=1", "games_per_actor=4", "num_simulations=4", "num_blocks=1", "filters=8", "fc=8",
            "batch_size=16", "min_games=4", "eval_games=2", "ladder=0", "eval_every=150", "checkpoint_every=150"]
    rows = alphazero_search.main(["--variants", "puct", "gumbel-caps", "--seeds", "0", "--minutes", "0.3",
                                  "--board-size", "4", "--win-length", "3", "--out", str(out),
                                  *(x for s in tiny for x in ("--set", s))])
    assert [r["variant"] for r in rows] == ["puct", "gumbel-caps"] and rows[0]["search"] == "puct"
    assert rows[1]["search"] == "gumbel" and rows[1]["full_search_prob"] == 0.25 and rows[1]["fast_simulations"] == 1
    for r in rows:
        assert r["frames"] > 0 and r["curve"] and r["curve"][-1]["train_s"] <= r["wall_s"]
        assert r["wall_s"] >= 18.0  # stopped by the time limit
    saved = [json.loads(line) for line in out.read_text().splitlines()]
    assert saved[0]["command"].startswith("python -m benchmarks.alphazero_search") and "date" in saved[0]
    assert "final anchored Elo by seed" in capsys.readouterr().out
