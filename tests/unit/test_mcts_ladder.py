"""modules/mcts_ladder.py: the rungs' strength grows with their playouts, a calibration rates them with MCTS-1000 at
0, calibration files keep other boards and match the search settings, and the shipped calibrations are the newest
measured ones (docs/results/mcts_ladder.jsonl, the documentation's table)."""

import json

import numpy as np
import pytest

from envs.board import Gomoku
from modules import mcts_ladder
from modules.players import match_scores
from tests.conftest import ROOT


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_rung_with_more_playouts_beats_one_with_far_fewer_as_either_colour(seed):
    rng = np.random.default_rng(seed)
    scores = match_scores(lambda n: Gomoku(n, 5, 4), mcts_ladder.rung_player(200, rng),
                                      mcts_ladder.rung_player(10, rng), 20, rng)
    assert scores.mean() >= 0.8 and scores[:10].mean() >= 0.7 and scores[10:].mean() >= 0.7, scores


def test_calibration_pairs_are_neighbours_and_two_apart_with_the_anchor_among_them():
    assert mcts_ladder.calibration_pairs([250, 500, 1000, 2000, 4000]) == [
        (250, 500), (500, 1000), (1000, 2000), (2000, 4000), (250, 1000), (500, 2000), (1000, 4000)]
    assert mcts_ladder.calibration_pairs([8, 16]) == [(8, 16), (16, 1000), (8, 1000)]


def test_a_calibration_rates_the_rungs_with_mcts_1000_at_zero_and_its_file_keeps_other_boards(tmp_path):
    entry = mcts_ladder.calibrate(lambda n: Gomoku(n, 4, 3), [4, 16], 2, np.random.default_rng(0))
    assert entry["ratings"]["1000"] == 0.0 and entry["se"]["1000"] == 0.0
    assert set(entry["ratings"]) == {"4", "16", "1000"} and entry["games_per_pair"] == 2
    assert [r[:2] for r in entry["record"]] == [["mcts16", "mcts4"], ["mcts1000", "mcts16"], ["mcts1000", "mcts4"]]
    assert all(sum(r[2:]) == 2 for r in entry["record"]) and entry["settings"] == mcts_ladder.settings(8, 2)
    path = tmp_path / "ladder.json"
    mcts_ladder.write_calibration(path, "other board", {"settings": {}, "ratings": {}})
    mcts_ladder.write_calibration(path, "gomoku 4x4 k3", entry)
    assert set(mcts_ladder.read_calibrations(path)) == {"other board", "gomoku 4x4 k3"}
    assert mcts_ladder.shipped_calibration("gomoku 4x4 k3", [4, 16], 8, 2, path)["ratings"] == entry["ratings"]
    assert mcts_ladder.shipped_calibration("gomoku 4x4 k3", [4, 16], 16, 2, path) is None  # other search settings
    assert mcts_ladder.shipped_calibration("gomoku 4x4 k3", [4, 32], 8, 2, path) is None  # a rung it does not rate
    assert mcts_ladder.shipped_calibration("gomoku 5x5 k4", [4, 16], 8, 2, path) is None


@pytest.mark.parametrize("board", ["gomoku 6x6 k4", "gomoku 8x8 k5"])
def test_the_shipped_calibrations_rate_every_rung_and_are_the_newest_measured(board):
    entry = mcts_ladder.shipped_calibration(board, mcts_ladder.RUNGS, 8, 2)
    assert entry is not None, f"{board} has no shipped calibration of the default rungs"
    ratings = [entry["ratings"][str(p)] for p in mcts_ladder.RUNGS]
    assert entry["ratings"][str(mcts_ladder.ANCHOR)] == 0.0 and ratings == sorted(ratings)  # more playouts, higher
    assert all(entry["se"][str(p)] <= 60 for p in mcts_ladder.RUNGS)
    assert {"command", "date", "commit", "machine"} <= set(entry)
    rows = [json.loads(line) for line in (ROOT / "docs" / "results" / "mcts_ladder.jsonl").read_text().splitlines()]
    newest = max((r for r in rows if r["board"] == board), key=lambda r: r["date"])
    assert {k: v for k, v in newest.items() if k != "board"} == entry
