"""The batched search: known values, a mate in one, tic-tac-toe with random rollouts, tree reuse, noise."""

import numpy as np
import pytest

from envs.board import Go, Gomoku
from modules import mcts
from modules.players import mcts_player, play_match, random_player
from tests.conftest import go_position


def bandit_evaluator(values):
    """Every state below root action a is worth ``values[a]`` to the root player (so Q(root, a) = values[a])."""

    def evaluate(states):
        prior = mcts.uniform_evaluator(states)[0]
        first = states.moves[:, 0]
        v = np.where(states.move_count % 2 == 1, -values[first], values[first])  # for the player to move there
        return prior, v.astype(np.float32)

    return evaluate


def test_visits_concentrate_on_the_best_action_of_a_bandit():
    values = np.linspace(-0.5, 0.5, 9)  # action 8 is best
    g = Gomoku(4, 3, 3)
    tree = mcts.new_tree(g, 420)
    mcts.search(tree, bandit_evaluator(values), 400, rng=np.random.default_rng(0))
    visits = tree.root_visits()
    assert (visits.argmax(-1) == 8).all()
    assert (visits[:, 8] > 0.5 * visits.sum(-1)).all()
    assert (visits.sum(-1) == 400).all()  # every simulation is one visit of a root action
    assert mcts.action_probabilities(tree, 0)[0].tolist() == [0] * 8 + [1]


def test_a_mate_in_one_is_found_with_few_simulations():
    g = Gomoku(1, 9, 5)
    for b, w in zip(["C5", "D5", "E5", "F5"], ["A1", "A3", "A5", "A7"]):
        g.step([g.gtp_to_action(b)])
        g.step([g.gtp_to_action(w)])
    tree = mcts.new_tree(g, 100)
    mcts.search(tree, mcts.uniform_evaluator, 64, rng=np.random.default_rng(0))
    assert g.action_to_gtp(int(tree.root_visits()[0].argmax())) in ("B5", "G5")
    assert tree.root_value()[0] > 0  # the won line pulls the mean value up


def test_leaves_of_all_games_go_to_one_evaluation_call():
    calls = []

    def evaluate(states):
        calls.append(states.num_games)
        return mcts.uniform_evaluator(states)

    g = Gomoku(16, 9, 5)
    tree = mcts.new_tree(g, 40)
    mcts.search(tree, evaluate, 32, leaves_per_round=8, rng=np.random.default_rng(0))
    assert calls[0] == 16 and max(calls) >= 16 * 7  # the roots together, then ~8 leaves × 16 games per call
    assert len(calls) <= 1 + 4  # 32 simulations in rounds of 8


@pytest.mark.slow
def test_plain_mcts_never_loses_tic_tac_toe_to_a_random_player_and_draws_itself():
    rng = np.random.default_rng(0)
    search = mcts_player(mcts.rollout_evaluator(rng, 4), 2000, select=mcts.ucb1(1.0))
    for colour in (1, -1):
        game = Gomoku(50, 3, 3)
        winners = play_match(game, *((search, random_player) if colour == 1 else (random_player, search)), rng)
        assert not (winners == -colour).any(), f"lost {(winners == -colour).sum()} of 50 as {colour}"
        assert (winners == colour).mean() > 0.8
    winners = play_match(Gomoku(20, 3, 3), search, search, rng)
    assert (winners == 0).all()


def test_tree_reuse_keeps_the_subtree_of_the_move_played():
    rng = np.random.default_rng(0)
    g = Gomoku(2, 5, 4)
    tree = mcts.new_tree(g, 400)
    mcts.search(tree, mcts.uniform_evaluator, 100, rng=rng)
    a = mcts.select_actions(tree, 0, rng)
    kept = tree.visits[np.arange(2), 0, a].copy()  # visits through the chosen child
    child = tree.children[np.arange(2), 0, a]
    child_visits = tree.visits[np.arange(2), child].sum(-1)
    g.step(a)
    mcts.advance(tree, a, g)
    assert np.array_equal(tree.root_visits().sum(-1), child_visits)
    assert (child_visits >= kept - 1).all() and (tree.num_nodes < 100).all()
    for b in range(2):  # the root's state is the game after the move
        assert np.array_equal(tree.states.board[b * tree.capacity], g.board[b])
    mcts.search(tree, mcts.uniform_evaluator, 50, rng=rng)
    assert (tree.root_visits().sum(-1) == child_visits + 50).all()


def test_dirichlet_noise_changes_only_the_root_prior_over_legal_moves():
    g = Go(1, 5)
    g.step([0])
    tree = mcts.new_tree(g, 20)
    mcts.search(tree, mcts.uniform_evaluator, 8, dirichlet=(0.25, 0.03), rng=np.random.default_rng(0))
    p = tree.prior[0, 0]
    assert p[0] == 0 and p.sum() == pytest.approx(1, abs=1e-5) and p.std() > 0.01


def test_a_full_tree_is_a_clear_error():
    with pytest.raises(RuntimeError, match="tree full"):
        mcts.search(mcts.new_tree(Gomoku(1, 5, 4), 10), mcts.uniform_evaluator, 50)


def test_go_search_passes_only_when_it_is_legal_and_ends_games():
    rng = np.random.default_rng(0)
    g = Go(4, 5)
    winners = play_match(g, mcts_player(mcts.uniform_evaluator, 16), random_player, rng)
    assert g.done.all() and set(winners.tolist()) <= {-1, 1}


def pass_loving(states):
    """A prior of 0.9 on the pass (what a small Go net learns early in self-play), value 0."""
    legal = states.legal_mask().astype(np.float32)
    prior = 0.1 * legal / legal.sum(-1, keepdims=True)
    prior[:, states.pass_action] += 0.9
    return prior, np.zeros(states.num_games, np.float32)


def test_pass_after_keeps_the_search_from_passing_early():
    g = Go(2, 5)
    g.step(g.random_actions(np.random.default_rng(0)))  # one move in: move 1
    for pass_after, searched in ((0, True), (1, True), (10, False)):
        tree = mcts.new_tree(g, 64, pass_after=pass_after)
        mcts.search(tree, pass_loving, 32)
        assert (tree.root_visits()[:, g.pass_action] > 0).all() == searched, pass_after
        assert tree.legal[:, 0, g.pass_action].all() == searched


def test_a_settling_search_fills_no_own_eye_and_passes_only_when_forced():
    g = go_position(5, ("B1", "A2", "C2", "B3", "D2", "D1")).take([0, 0])  # two games; black: eyes at A1, B2, C1
    eyes = [g.gtp_to_action(v) for v in ("A1", "B2", "C1")]
    tree = mcts.new_tree(g, 128, settle=True)
    mcts.search(tree, pass_loving, 64)  # a prior that loves the pass
    assert (tree.root_visits()[:, g.pass_action] == 0).all() and (tree.root_visits()[:, eyes] == 0).all()
    assert not tree.legal[:, :, eyes].any()  # nowhere in the tree: black's eyes are never black's moves
    plain = mcts.new_tree(g, 128)
    mcts.search(plain, pass_loving, 64)
    assert (plain.root_visits()[:, g.pass_action] > 0).all()  # without the rule it passes at once


def test_temperature_one_samples_by_visits_and_zero_takes_the_most_visited():
    g = Gomoku(2, 3, 3)
    tree = mcts.new_tree(g, 4)
    tree.visits[:, 0, :3] = [[1, 3, 0], [2, 2, 4]]
    pi = mcts.action_probabilities(tree, np.array([1.0, 0.0]))
    assert pi[0, :3].tolist() == [0.25, 0.75, 0] and pi[1, :3].tolist() == [0, 0, 1]
    assert mcts.action_probabilities(tree, 0.5)[0, :3].tolist() == pytest.approx([0.1, 0.9, 0])
    assert mcts.temperature_schedule(np.array([0, 15, 16, 40])).tolist() == [1, 1, 0, 0]
    rng = np.random.default_rng(0)
    draws = np.concatenate([mcts.select_actions(tree, 1.0, rng)[:1] for _ in range(2000)])
    assert abs((draws == 1).mean() - 0.75) < 0.04 and set(draws.tolist()) <= {0, 1}
