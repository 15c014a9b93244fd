"""benchmarks/mcts_speed.py runs (a tiny case) and reports a rate against the book's."""

import os
import sys
from pathlib import Path

import pytest

from benchmarks import book_mcts, mcts_speed

# A checkout of the book's AlphaZero repository, if this machine has one (the book's code is not part of ours).
BOOK_CODE = os.environ.get("ART_OF_RL_BOOK_CODE", "")


def test_mcts_speed_measures_a_tree_case_and_a_network_case(monkeypatch):
    r = mcts_speed.measure("gomoku-tree", 2, compile_net=False, book_rate=4200.0)
    assert r["sims_per_s"] > 0 and r["ratio"] == round(r["sims_per_s"] / 4200.0, 2)
    monkeypatch.setitem(mcts_speed.CASES, "go-net", ("go", 9, dict(num_blocks=1, filters=8, fc=8, padding=1), 16))
    r = mcts_speed.measure("go-net", 2, compile_net=False, book_rate=225.0)
    assert r["simulations"] == 16 and r["sims_per_s"] > 0


def test_book_code_that_is_not_the_books_repository_is_one_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="--book-code: .* holds no alpha_zero/core/mcts_v2.py"):
        book_mcts.load(tmp_path, "go", 9)


@pytest.mark.skipif(not (BOOK_CODE and (Path(BOOK_CODE) / "alpha_zero").is_dir()),
                    reason="the book's code is not on this machine: set ART_OF_RL_BOOK_CODE to a checkout of its "
                           "AlphaZero repository to time its mcts_v2 (benchmarks/book_mcts.py)")
def test_the_books_search_is_timed_on_the_board_asked_for():
    # Gomoku 13 first, then Go 9 and 7: the book's Go engine fixes its size at import, so each is a fresh one
    stand_ins = {name: sys.modules.get(name) for name in ("gym", "six", "sgf")}
    for game, size in (("gomoku", 13), ("go", 9), ("go", 7)):
        assert book_mcts.load(BOOK_CODE, game, size).env.__name__.endswith(game)
        r = book_mcts.measure(BOOK_CODE, game, size, 24, network=False, positions=2)
        assert r["simulations"] >= 2 * 24 and r["sims_per_s"] > 0 and r["net_positions_per_s"] > 0
    assert book_mcts.load(BOOK_CODE, "go", 9).env.go.N == 9
    # the stand-ins for the book's old dependencies are gone again (TorchRL would take a "gym" for the real one)
    assert {name: sys.modules.get(name) for name in stand_ins} == stand_ins
