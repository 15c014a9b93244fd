"""benchmarks/alphazero_eval_simulations.py: a Gomoku run directory's network (here an untrained one of tiny sizes on
4×4, k 3) against pure MCTS rungs at each simulation count, one row per match; a tic-tac-toe run's against every line
of perfect play; a Go run, or a directory that is no run, is refused."""

import json

import pytest
import torch

from benchmarks import alphazero_eval_simulations
from recipes import alphazero
from recipes.common.config import resolved


def run_dir(tmp_path, **options):
    cfg = alphazero.Config(**dict(board_size=4, win_length=3, num_blocks=1, filters=8, fc=8) | options)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(resolved(cfg)))
    torch.save(alphazero.make_network(cfg).state_dict(), run / "checkpoint.pt")
    return run


def test_each_simulation_count_and_rung_is_one_row(tmp_path):
    run, out = run_dir(tmp_path), tmp_path / "rows.jsonl"
    rows = alphazero_eval_simulations.main([str(run), "--simulations", "2", "8", "--rungs", "4", "--games", "4",
                                            "--out", str(out)])
    assert [(r["simulations"], r["rung"], r["games"]) for r in rows] == [(2, 4, 4), (8, 4, 4)]
    assert all(0 <= r["score"] <= 1 and r["board"] == "4x4 k3" and r["search"] == "gumbel" for r in rows)
    saved = [json.loads(line) for line in out.read_text().splitlines()]
    assert saved == rows and saved[0]["command"].startswith("python -m benchmarks.alphazero_eval_simulations")


def test_a_go_run_and_a_directory_without_config_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        alphazero_eval_simulations.main([str(tmp_path)])
    assert e.value.code == 2 and "is not a run directory" in capsys.readouterr().err
    go = tmp_path / "go"
    go.mkdir()
    (go / "config.json").write_text(json.dumps(resolved(alphazero.Config(env="go"))))
    with pytest.raises(SystemExit):
        alphazero_eval_simulations.main([str(go), "--out", str(tmp_path / "x.jsonl")])
    assert "the ladder and perfect play are Gomoku's" in capsys.readouterr().err and not (tmp_path / "x.jsonl").exists()


def test_a_tic_tac_toe_run_is_judged_against_every_line_of_perfect_play(tmp_path):
    run = run_dir(tmp_path, board_size=3, search="gumbel")
    rows = alphazero_eval_simulations.main([str(run), "--simulations", "2", "4", "--out", str(tmp_path / "r.jsonl")])
    assert [r["simulations"] for r in rows] == [2, 4] and all(r["opponent"] == "perfect play, every line" for r in rows)
    assert all(0 < r["losing_moves"] <= r["positions"] for r in rows)  # an untrained network loses somewhere
