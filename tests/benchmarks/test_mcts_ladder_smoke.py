"""benchmarks/mcts_ladder.py calibrates a tiny ladder: the board's entry, with how it was made, goes into the
calibration file (other boards kept) and onto the results rows, and the evaluator's lookup finds it."""

import json

import pytest

from benchmarks import mcts_ladder as benchmark
from modules import mcts_ladder


def test_a_calibration_goes_into_the_shipped_file_and_the_results_rows(tmp_path, capsys):
    shipped, results = tmp_path / "mcts_ladder.json", tmp_path / "mcts_ladder.jsonl"
    mcts_ladder.write_calibration(shipped, "gomoku 6x6 k4", {"settings": {}, "ratings": {}})
    argv = ["--board-size", "4", "--win-length", "3", "--rungs", "4", "16", "--games", "2",
            "--shipped", str(shipped), "--results", str(results)]
    entry = benchmark.main(argv)
    boards = mcts_ladder.read_calibrations(shipped)
    assert set(boards) == {"gomoku 4x4 k3", "gomoku 6x6 k4"} and boards["gomoku 4x4 k3"] == entry
    assert {"command", "date", "commit", "machine", "seconds", "record"} <= set(entry)
    assert entry["command"].startswith("python -m benchmarks.mcts_ladder --board-size 4")
    row = json.loads(results.read_text())
    assert row["board"] == "gomoku 4x4 k3" and row["ratings"] == entry["ratings"] == boards["gomoku 4x4 k3"]["ratings"]
    assert mcts_ladder.shipped_calibration("gomoku 4x4 k3", [4, 16], 8, 2, shipped) == entry
    assert "MCTS-16:" in capsys.readouterr().out


def test_too_few_games_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--board-size", "4", "--win-length", "3", "--games", "1", "--quick"])
    assert e.value.code == 2 and "--games must be at least 2" in capsys.readouterr().err
