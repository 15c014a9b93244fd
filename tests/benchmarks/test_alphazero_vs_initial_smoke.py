"""benchmarks/alphazero_vs_initial.py: a run directory's matches (recipes.alphazero.vs_initial, whose own check on a
real run is in tests/recipes/test_alphazero.py) appended as one JSON line; anything else is refused."""

import json

import pytest

from benchmarks import alphazero_vs_initial
from recipes import alphazero
from recipes.common import config


def test_the_matches_of_a_run_directory_are_appended_as_one_line(tmp_path, monkeypatch):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")
    calls = []

    def matches(run_dir, games, simulations, seed):
        calls.append((run_dir, games, simulations, seed))
        return {"run_dir": run_dir, "final vs initial": 0.75}

    monkeypatch.setattr(alphazero, "vs_initial", matches)
    monkeypatch.setattr(config, "configure_process", lambda: None)
    out = tmp_path / "out" / "o.jsonl"
    rows = [alphazero_vs_initial.main([str(tmp_path / "run"), "--games", "4", "--simulations", "8",
                                       "--out", str(out)]) for _ in range(2)]
    assert calls == [(str(tmp_path / "run"), 4, 8, 1)] * 2
    assert [json.loads(line) for line in out.read_text().splitlines()] == rows  # appended, with how it was made
    assert rows[0]["final vs initial"] == 0.75 and rows[0]["command"].startswith("python -m benchmarks.alphazero")
    assert {"date", "commit", "machine"} <= set(rows[0])


def test_a_directory_without_config_json_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        alphazero_vs_initial.main([str(tmp_path)])
    assert e.value.code == 2 and "is not a run directory of recipes.alphazero" in capsys.readouterr().err
