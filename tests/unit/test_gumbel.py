"""Gumbel search (modules/gumbel.py): Sequential Halving's schedule, bandits of known values, the improved policy,
the budget, and the players and self-play that use it."""

import numpy as np
import pytest

from envs.board import Gomoku
from modules import gumbel, mcts
from modules.players import mcts_player, play_match
from modules.self_play import play_games
from tests.unit.test_mcts import bandit_evaluator


def misleading_bandit(values, prior):
    """``bandit_evaluator`` with the network's prior ``prior`` over the root's actions (uniform below)."""
    base = bandit_evaluator(values)

    def evaluate(states):
        p, v = base(states)
        at_root = states.move_count == 0
        p[at_root] = prior
        return p, v

    return evaluate


@pytest.mark.parametrize("m,n", [(9, 16), (16, 8), (16, 64), (4, 32), (2, 5), (1, 6), (16, 200)])
def test_the_halving_phases_spend_every_simulation_and_halve(m, n):
    starts, kept = gumbel.halving_phases(m, n)
    assert starts[0] == 0 and (np.diff(starts) > 0).all() and starts[-1] < max(n, 1)
    assert kept[0] == m and (np.diff(kept) <= 0).all() and (kept[1:] >= 2).all()
    if m > 2 and len(kept) > 1:  # (16 actions, 8 simulations: one phase, half of them visited once)
        assert kept[1] == max(2, m // 2)
    per_phase = np.diff(np.append(starts, max(n, starts[-1] + kept[-1])))
    assert (per_phase[:-1] % kept[:-1] == 0).all()  # every kept action gets the same visits in a whole phase


def test_collisions_do_not_upset_the_halving():
    """A deterministic interior sends repeated descents of one round into the same subtree, where they collide
    and are taken again: the root's visits still follow the halving (the survivors of each phase get most)."""
    g = Gomoku(4, 3, 3)
    for a in (0, 7, 8):
        g.step([a] * 4)
    tree = mcts.new_tree(g, 80)
    out = gumbel.gumbel_search(tree, mcts.uniform_evaluator, 64, np.random.default_rng(0), gumbel_scale=0.0)
    visits = np.sort(tree.root_visits(), -1)[:, ::-1]
    assert (tree.root_visits().sum(-1) == 64).all()
    assert (visits[:, 0] - visits[:, 1] <= 2).all() and (visits[:, 1] > 2 * visits[:, 2]).all()
    assert (tree.root_visits()[np.arange(4), out.action] >= visits[:, 1]).all()  # the move is a survivor


def test_a_bandit_best_action_is_found_with_a_handful_of_simulations_even_under_a_misleading_prior():
    values = np.linspace(-0.5, 0.5, 9)  # action 8 is best
    prior = np.full(9, 0.4 / 8, np.float32)
    prior[0] = 0.6  # the network prefers the worst action
    for sims in (9, 12, 16):
        tree = mcts.new_tree(Gomoku(8, 3, 3), sims + 10)
        out = gumbel.gumbel_search(tree, misleading_bandit(values, prior), sims, np.random.default_rng(sims),
                                   gumbel_scale=0.0)
        assert (out.action == 8).all(), (sims, out.action)
        assert (tree.root_visits().sum(-1) == sims).all()  # every simulation is one visit of a root action
        assert (out.policy.argmax(-1) == 8).all()  # π' moved from the prior's choice to the best action


def test_with_gumbel_noise_the_move_is_a_sample_that_favours_better_actions():
    values = np.linspace(-0.5, 0.5, 9)
    tree = mcts.new_tree(Gomoku(400, 3, 3), 30)
    out = gumbel.gumbel_search(tree, bandit_evaluator(values), 16, np.random.default_rng(0))
    counts = np.bincount(out.action, minlength=9)
    assert counts[8] == counts.max() and counts[8] > 0.3 * 400  # mostly the best …
    assert (counts > 0).sum() >= 4  # … but a sample: self-play explores through the noise
    assert counts[5:].sum() > 3 * counts[:4].sum()


def test_the_improved_policy_is_worth_at_least_the_prior_on_random_trees():
    rng = np.random.default_rng(0)
    for _ in range(200):  # random statistics of a node: the policy improvement holds for any of them
        A = int(rng.integers(2, 30))
        p = rng.dirichlet(np.full(A, 0.3)).astype(np.float32)[None]
        n = (rng.integers(0, 6, A) * (rng.random(A) < 0.6))[None]
        w = (n * rng.uniform(-1, 1, A)).astype(np.float32)
        v = rng.uniform(-1, 1, 1).astype(np.float32)
        legal = p > 0
        q = gumbel.completed_q(n, w, p, v)
        pi = gumbel.improved_policy(n, w, p, v, legal)
        assert (pi * q).sum() >= (p * q).sum() - 1e-5
    # and at the roots of real searches with a random network
    def random_net(states):
        legal = states.legal_mask()
        logits = rng.normal(size=legal.shape)
        p = np.where(legal, np.exp(logits), 0)
        return p / p.sum(-1, keepdims=True), rng.uniform(-1, 1, states.num_games).astype(np.float32)

    g = Gomoku(32, 5, 4)
    g.step(rng.integers(0, 25, 32))
    tree = mcts.new_tree(g, 40)
    out = gumbel.gumbel_search(tree, random_net, 24, rng)
    root = (tree.visits[:, 0], tree.value_sum[:, 0], tree.prior[:, 0], tree.node_value[:, 0])
    q = gumbel.completed_q(*root)
    assert ((out.policy * q).sum(-1) >= (tree.prior[:, 0] * q).sum(-1) - 1e-5).all()
    assert np.allclose(out.policy.sum(-1), 1, atol=1e-5) and not (out.policy[~tree.legal[:, 0]] > 0).any()


def test_budgets_per_game_and_a_fresh_tree_only():
    tree = mcts.new_tree(Gomoku(3, 4, 3), 40)
    gumbel.gumbel_search(tree, mcts.uniform_evaluator, np.array([4, 0, 20]), np.random.default_rng(0))
    assert tree.root_visits().sum(-1).tolist() == [4, 0, 20]
    with pytest.raises(ValueError, match="fresh roots"):
        gumbel.gumbel_search(tree, mcts.uniform_evaluator, 4, np.random.default_rng(0))


def test_a_mate_in_one_with_eight_simulations():
    g = Gomoku(4, 9, 5)
    for b, w in zip(["C5", "D5", "E5", "F5"], ["A1", "A3", "A5", "A7"]):
        g.step([g.gtp_to_action(b)] * 4)
        g.step([g.gtp_to_action(w)] * 4)

    def net(states):  # a prior that likes the winning points, value 0 everywhere else
        p = mcts.uniform_evaluator(states)[0]
        for a in (g.gtp_to_action("B5"), g.gtp_to_action("G5")):
            p[:, a] += 1.0
        return p / p.sum(-1, keepdims=True), np.zeros(states.num_games, np.float32)

    out = gumbel.gumbel_search(mcts.new_tree(g, 20), net, 8, np.random.default_rng(0))
    assert {g.action_to_gtp(int(a)) for a in out.action} <= {"B5", "G5"}


def test_gumbel_players_and_self_play():
    rng = np.random.default_rng(0)
    me = mcts_player(mcts.rollout_evaluator(rng), 32, search="gumbel", opening_moves=2)
    other = mcts_player(mcts.rollout_evaluator(rng), 4, select=mcts.ucb1(1.0))
    winners = play_match(Gomoku(16, 3, 3), me, other, rng)
    assert (winners >= 0).all()  # 32 simulations as black do not lose tic-tac-toe to 4
    out = play_games(Gomoku(8, 5, 4), mcts.uniform_evaluator, num_simulations=12, rng=rng, search="gumbel")
    pi = out.positions["pi"].float()
    assert out.positions.shape[0] == int(out.lengths.sum())
    assert np.allclose(pi.sum(-1).numpy(), 1, atol=1e-2)
    assert "policy_weight" not in out.positions.keys()  # no playout caps: every π is a target
    with pytest.raises(ValueError, match="puct or gumbel"):
        mcts_player(mcts.uniform_evaluator, 4, search="muzero")


def test_self_plays_gumbel_scale_is_its_only_randomness():
    """Gumbel self-play draws nothing but the root's noise: at scale 0 two generators play the same games, at the
    paper's scale 1 they do not."""
    def games(scale, seed):
        out = play_games(Gomoku(8, 4, 3), mcts.uniform_evaluator, num_simulations=8, search="gumbel",
                         gumbel_scale=scale, rng=np.random.default_rng(seed))
        return out.positions["pi"].numpy(), out.lengths

    (pi0, n0), (pi1, n1) = games(0.0, 0), games(0.0, 1)
    assert (n0 == n1).all() and np.array_equal(pi0, pi1)
    (pi0, n0), (pi1, n1) = games(1.0, 0), games(1.0, 1)
    assert not ((n0 == n1).all() and np.array_equal(pi0, pi1))
