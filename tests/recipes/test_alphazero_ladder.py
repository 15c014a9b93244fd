"""Chapter 14, AlphaZero's MCTS ladder: the evaluator plays pure MCTS rungs of fixed Elo on Gomoku boards above
tic-tac-toe and rates the network on them (anchored_elo), keeps the calibration and the games in its state, and a
run reports both in summary.json and win_rates.png."""

import copy
import json

import numpy as np
import pytest

pytest.importorskip("ray")

from modules import mcts_ladder  # noqa: E402
from recipes import alphazero  # noqa: E402
from recipes.common.plots import plt  # noqa: E402
from tests.conftest import run_main  # noqa: E402
from tests.recipes.test_alphazero import SMOKE  # noqa: E402

# Gomoku 4×4, k 3 (no shipped calibration: the first evaluation measures one), a tiny net, two cheap rungs
TINY = dict(board_size=4, win_length=3, num_blocks=1, filters=8, fc=8, eval_games=2, eval_simulations=4,
            ladder=(4, 8), ladder_calibration_games=2, logger="none", quiet=True)


def test_the_evaluator_plays_the_rungs_and_its_state_keeps_calibration_and_games(tmp_path, monkeypatch):
    cfg = alphazero.Config(**TINY)
    net = alphazero.make_network(cfg)
    evaluator = alphazero.Evaluator(cfg, net, "cpu")
    evaluator.run_dir = tmp_path
    first = evaluator(0)
    assert {"elo", "win_rate_vs_random", "win_rate_vs_mcts", "win_rate_vs_mcts4", "win_rate_vs_mcts8",
            "anchored_elo", "anchored_elo_se"} <= set(first)
    assert np.isfinite(first["anchored_elo"]) and first["anchored_elo_se"] > 0
    assert evaluator.ladder.source == "measured"  # and written to the run directory
    assert mcts_ladder.read_calibrations(tmp_path / "mcts_ladder.json")["gomoku 4x4 k3"] == \
        evaluator.ladder.calibration
    state = copy.deepcopy(evaluator.state_dict())
    second = evaluator(1)
    # the game record: per evaluation the games against the previous network and against each rung
    assert [r[:2] for r in evaluator.ladder.record] == [["net1", "net0"], ["net1", "mcts4"], ["net1", "mcts8"],
                                                        ["net2", "net1"], ["net2", "mcts4"], ["net2", "mcts8"]]

    def no_calibration(*args, **kwargs):
        raise AssertionError("a restored evaluator calibrated again")

    monkeypatch.setattr(mcts_ladder, "calibrate", no_calibration)
    restored = alphazero.Evaluator(cfg, net, "cpu")
    restored.load_state_dict(state)
    assert restored(1) == second


def test_the_ladder_is_for_gomoku_above_tic_tac_toe_uses_the_shipped_calibration_and_can_be_switched_off():
    for options in (dict(board_size=3, win_length=3), dict(env="go", board_size=5),
                    dict(board_size=6, win_length=4, ladder=(0,))):
        cfg = alphazero.Config(**options)
        assert alphazero.Evaluator(cfg, alphazero.make_network(cfg), "cpu").ladder is None, options
    cfg = alphazero.Config(board_size=6, win_length=4)
    ladder = alphazero.Evaluator(cfg, alphazero.make_network(cfg), "cpu").ladder
    assert ladder.rungs == mcts_ladder.RUNGS and ladder.games == cfg.eval_games == 50
    assert ladder.calibrated() == mcts_ladder.shipped_calibration("gomoku 6x6 k4", mcts_ladder.RUNGS, 8, 2)
    assert ladder.source == "shipped"
    cfg = alphazero.Config(board_size=6, win_length=4, ladder_games=10, ladder=(500, 4000))
    assert alphazero.Evaluator(cfg, alphazero.make_network(cfg), "cpu").ladder.games == 10


@pytest.mark.parametrize("argv, option", [
    (["--ladder", "-5"], "--ladder"),
    (["--ladder-games", "-1"], "--ladder-games"),
    (["--ladder-calibration-games", "1"], "--ladder-calibration-games"),
])
def test_bad_ladder_options_are_one_line_and_exit_2(argv, option, monkeypatch, capsys):
    code, out, err = run_main("alphazero", [*argv, "--logger", "none"], monkeypatch, capsys)
    assert code == 2 and err.startswith(f"error: {option}") and len(err.strip().splitlines()) == 1, err


def test_a_small_gomoku_run_reports_the_ladder_in_summary_and_win_rates(local_ray, tmp_path, monkeypatch):
    """The SMOKE run of tests/recipes/test_alphazero.py on Gomoku 4×4, k 3 with two cheap rungs."""
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # the figures, kept open to be read
    run = tmp_path / "run"
    alphazero.train(alphazero.Config(**{**SMOKE, "board_size": 4, "ladder": (4, 8), "ladder_calibration_games": 2},
                                     run_dir=str(run)))
    s = json.loads((run / "summary.json").read_text())
    assert set(s["vs_mcts_ladder"]) == {"4", "8"} and s["mcts_ladder_calibration"] == "measured"
    assert all(0 <= rung["win_rate"] <= 1 and np.isfinite(rung["elo"]) for rung in s["vs_mcts_ladder"].values())
    assert np.isfinite(s["anchored_elo"]) and s["final_eval_anchored_elo"] == s["anchored_elo"]
    assert s["vs_mcts_ladder"]["8"]["win_rate"] == s["final_eval_win_rate_vs_mcts8"]
    assert (run / "mcts_ladder.json").is_file() and (run / "win_rates.png").is_file()
    labels = [[t.get_text() for t in ax.get_legend().get_texts()] for f in figures for ax in f.axes
              if ax.get_legend() is not None]
    assert any({"win rate vs mcts4", "win rate vs mcts8", "anchored Elo (right axis)"} <= set(ls) for ls in labels)
