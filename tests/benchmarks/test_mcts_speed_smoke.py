"""benchmarks/mcts_speed.py runs (a tiny case) and reports a rate against the book's."""

from benchmarks import mcts_speed


def test_mcts_speed_measures_a_tree_case_and_a_network_case(monkeypatch):
    r = mcts_speed.measure("gomoku-tree", 2, compile_net=False)
    assert r["sims_per_s"] > 0 and r["ratio"] == round(r["sims_per_s"] / 4200.0, 2)
    monkeypatch.setitem(mcts_speed.CASES, "go-net", ("go", 9, dict(num_blocks=1, filters=8, fc=8, padding=1), 16))
    r = mcts_speed.measure("go-net", 2, compile_net=False)
    assert r["simulations"] == 16 and r["sims_per_s"] > 0
