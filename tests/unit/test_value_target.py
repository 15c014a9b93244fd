"""Self-play's value target (modules/self_play.py): the outcome z, or with search_value_weight λ the mix
(1 − λ) · z + λ · v of z and the root search's value v (Gumbel's Σ π' · completed Q); and random opening moves."""

import numpy as np
import pytest

from envs.board import Gomoku
from modules import gumbel, mcts
from modules.self_play import play_games
from tests.unit.test_gumbel import misleading_bandit


def test_gumbels_root_value_is_the_improved_policys_value_on_a_bandit():
    values = np.linspace(-0.5, 0.5, 9)  # Q(root, a) = values[a] once a is visited
    prior = np.full(9, 0.4 / 8, np.float32)
    prior[0] = 0.6  # the network prefers the worst action
    tree = mcts.new_tree(Gomoku(4, 3, 3), 30)
    out = gumbel.gumbel_search(tree, misleading_bandit(values, prior), 18, np.random.default_rng(0))
    assert (tree.root_visits() > 0).all()  # every action visited: completed Q is Q
    np.testing.assert_allclose(out.value, out.policy @ values, atol=1e-5)
    assert (out.value > prior @ values + 0.3).all() and (out.value <= values.max() + 1e-6).all()


def searched_values(monkeypatch, search):
    """Patches self-play's search to record, per move, each searched game and the root's value after it."""
    calls = []
    if search == "gumbel":
        real = gumbel.gumbel_search

        def spy(tree, *args, **kwargs):
            out = real(tree, *args, **kwargs)
            live = np.flatnonzero(out.action >= 0)
            calls.append((live, out.value[live].copy()))
            return out

        monkeypatch.setattr("modules.self_play.gumbel.gumbel_search", spy)
    else:
        real = mcts.search

        def spy(tree, *args, **kwargs):
            live = np.flatnonzero(~tree.terminal[:, 0])
            real(tree, *args, **kwargs)
            calls.append((live, tree.root_value()[live].copy()))

        monkeypatch.setattr("modules.self_play.mcts.search", spy)
    return calls


@pytest.mark.parametrize("search", ["puct", "gumbel"])
def test_the_value_target_mixes_the_outcome_with_the_searchs_value(monkeypatch, search):
    def play(weight):
        return play_games(Gomoku(6, 4, 3), mcts.uniform_evaluator, num_simulations=12, search=search,
                          rng=np.random.default_rng(3), search_value_weight=weight)

    z = play(0.0).positions["z"].numpy()
    calls = searched_values(monkeypatch, search)
    out = play(1.0)  # the weight changes the targets only: the same games are played
    v = out.positions["z"].numpy()
    games = np.concatenate([g for g, _ in calls])
    order = np.argsort(games, kind="stable")  # positions are stored game by game, in move order
    np.testing.assert_allclose(v, np.concatenate([x for _, x in calls])[order], atol=1e-6)
    assert set(np.unique(z)) <= {-1.0, 0.0, 1.0} and not set(np.unique(v)) <= {-1.0, 0.0, 1.0}
    start = np.concatenate([[0], np.cumsum(out.lengths)[:-1]])
    assert (z[start] == out.winners).all()  # λ = 0: the outcome, for the player to move (the book's)
    np.testing.assert_allclose(play(0.25).positions["z"].numpy(), 0.75 * z + 0.25 * v, atol=1e-6)


@pytest.mark.parametrize("search", ["puct", "gumbel"])
def test_the_searchs_value_is_for_the_player_to_move(search):
    """A decided game's last position is one where the mover wins with its move (tic-tac-toe on 4×4, k 3): stored
    with λ = 1, its target (the search's value, the search having found the win) is positive for that mover."""
    out = play_games(Gomoku(24, 4, 3), mcts.uniform_evaluator, num_simulations=12, search=search,
                     rng=np.random.default_rng(0), search_value_weight=1.0)
    last = np.cumsum(out.lengths) - 1
    won = out.winners != 0
    assert won.sum() > 12 and out.positions["z"].numpy()[last[won]].mean() > 0.25


def test_random_opening_moves_are_uniform_and_only_the_first_k_are():
    """With random_moves 1 the first move of each game is uniformly random and the rest are the search's (Gumbel
    at scale 0 with a uniform network is deterministic, so one first move gives one second move); every position is
    still stored."""
    def first_two(random_moves):
        out = play_games(Gomoku(450, 3, 3), mcts.uniform_evaluator, num_simulations=8, search="gumbel",
                         gumbel_scale=0.0, rng=np.random.default_rng(5), random_moves=random_moves)
        assert out.positions.shape[0] == int(out.lengths.sum())
        start = np.concatenate([[0], np.cumsum(out.lengths)[:-1]])
        stones = out.positions["stones"][:, 0].reshape(out.positions.shape[0], -1).numpy()  # the board, mover's view
        first = (stones[start + 1] != 0).argmax(-1)
        second = (stones[start + 2] != 0) & (stones[start + 1] == 0)
        return first, second.argmax(-1)

    first, second = first_two(1)
    counts = np.bincount(first, minlength=9)
    assert counts.min() >= 25 and counts.max() <= 80  # 50 expected of each
    assert all(len(set(second[first == a])) == 1 for a in range(9))  # the second move: the search's
    first, _ = first_two(0)
    assert len(set(first)) == 1


def test_random_opening_moves_with_the_books_search_and_its_tree_reuse():
    """PUCT keeps the subtree below the move played; after random moves it starts afresh where that child was never
    expanded. Two random moves: both vary, every game ends, every position is stored."""
    def first_points_first(states):  # a prior sharp on the lowest free point: the search's moves hardly vary
        p, v = mcts.uniform_evaluator(states)
        p = p * np.exp(-3.0 * np.arange(p.shape[1]))
        return p / p.sum(-1, keepdims=True), v

    out = play_games(Gomoku(64, 3, 3), first_points_first, num_simulations=8, rng=np.random.default_rng(2),
                     random_moves=2, opening_moves=0, dirichlet=None)  # τ 0, no root noise
    assert out.positions.shape[0] == int(out.lengths.sum()) and (out.lengths >= 5).all()
    start = np.concatenate([[0], np.cumsum(out.lengths)[:-1]])
    boards = (out.positions["stones"][:, 0].reshape(out.positions.shape[0], -1).numpy() != 0)
    first = boards[start + 1].argmax(-1)
    second = (boards[start + 2] & ~boards[start + 1]).argmax(-1)
    assert len(set(first)) >= 6 and len(set(second)) >= 6


def test_bad_targets_and_random_moves_are_refused():
    for kwargs in ({"search_value_weight": 1.5}, {"random_moves": -1}):
        with pytest.raises(ValueError, match="search_value_weight must be in"):
            play_games(Gomoku(2, 3, 3), mcts.uniform_evaluator, num_simulations=4, rng=np.random.default_rng(0),
                       **kwargs)
