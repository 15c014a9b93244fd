"""Unit oracles for the sampling pieces: ε-greedy, ε-soft, first visits, one TD update by hand."""

import pytest
import torch

from envs.book_mdps import from_dynamics, service_dog
from modules.exploration import linear_epsilon
from modules.tabular import mc, td
from modules.tabular.policies import epsilon_greedy, epsilon_soft, sample_action


def g(seed=0):
    return torch.Generator().manual_seed(seed)


def test_epsilon_greedy_frequencies_and_random_ties():
    q = torch.tensor([[1.0, 3.0, 3.0, -5.0]]).expand(200_000, 4)
    legal = torch.tensor([[True, True, True, False]]).expand(200_000, 4)
    a = epsilon_greedy(q, legal, 0.3, g())
    freq = torch.bincount(a, minlength=4).double() / a.numel()
    # greedy ties (1, 2) split 0.7 evenly; exploration spreads 0.3 over the 3 legal actions; 3 is illegal
    assert freq.tolist() == pytest.approx([0.1, 0.45, 0.45, 0.0], abs=0.005)


def test_epsilon_greedy_ignores_illegal_maxima():
    q = torch.tensor([[-1.0, -2.0, 0.0]])
    legal = torch.tensor([[True, True, False]])
    assert int(epsilon_greedy(q, legal, 0.0, g())[0]) == 0


def test_epsilon_soft_is_a_distribution_with_the_book_probabilities():
    Q = torch.tensor([[[0.0, 5.0, 1.0], [2.0, 0.0, 0.0]]], dtype=torch.float64)
    legal = torch.tensor([[True, True, True], [True, False, True]])
    pi = epsilon_soft(Q, legal, 0.3, g())
    assert pi[0, 0].tolist() == pytest.approx([0.1, 0.8, 0.1])  # 1 − ε + ε/|A| on the greedy action
    assert pi[0, 1].tolist() == pytest.approx([0.85, 0.0, 0.15])


def test_sample_action_follows_pi():
    pi = torch.tensor([[0.2, 0.0, 0.8]], dtype=torch.float64)
    a = sample_action(pi, torch.zeros(100_000, dtype=torch.int64), g())
    assert (a == 1).sum() == 0
    assert float((a == 2).double().mean()) == pytest.approx(0.8, abs=0.01)


def test_linear_epsilon_schedule():
    eps = linear_epsilon(torch.tensor([0.0, 0.5, 1.0, 2.0]), 1.0, 0.01)
    assert eps.tolist() == pytest.approx([1.0, 0.505, 0.01, 0.01])


def test_first_visit_mask_literal():
    keys = torch.tensor([[0, 1, 0, 2, 1], [3, 3, 3, 0, 0]])
    mask = torch.tensor([[True] * 5, [True, True, True, False, False]])
    got = mc.first_visit_mask(keys, mask, 4)
    assert got.tolist() == [[True, True, False, True, False], [True, False, False, False, False]]


def chain():
    """s0 -a-> s1 (reward 1) -a-> end (reward 2): V = [1 + 2γ, 2] exactly."""
    return from_dynamics("chain", {"s0": {"a": (1.0, [(1, "s1")])}, "s1": {"a": (2.0, [(1, "end")])}},
                         start="s0", terminal=("end",))


def test_one_q_learning_update_by_hand():
    mdp = chain()
    runs = td.Runs(mdp, torch.tensor([1]), eps_start=0.0, eps_end=0.0, generator=g())
    Q = td.q_learning(mdp, 0.5, 0.1, runs)
    assert Q[0].tolist() == [[pytest.approx(0.1)], [0.0], [0.0]]  # Q(s0,a) ← 0 + 0.1 (1 + 0.5·0 − 0)
    runs = td.Runs(mdp, torch.tensor([3]), eps_start=0.0, eps_end=0.0, generator=g())
    Q = td.q_learning(mdp, 0.5, 0.1, runs)
    # step 2: Q(s1,a) ← 0.1·2 = 0.2 (terminal next state: no bootstrap); step 3: Q(s0,a) ← 0.1 + 0.1(1 + 0.5·0.2 − 0.1)
    assert Q[0, :2, 0].tolist() == pytest.approx([0.1 + 0.1 * (1 + 0.1 - 0.1), 0.2])


@pytest.mark.parametrize("algo", ["q", "double_q", "sarsa", "n_step_2", "n_step_3", "td0", "n_step_td_2"])
def test_td_methods_converge_on_a_chain(algo):
    mdp, gamma = chain(), 0.5
    runs = td.Runs(mdp, torch.full((4,), 3000), eps_start=0.0, eps_end=0.0, generator=g())
    fns = {"q": lambda: td.q_learning(mdp, gamma, 0.05, runs),
           "double_q": lambda: td.q_learning(mdp, gamma, 0.05, runs, double=True),
           "sarsa": lambda: td.sarsa(mdp, gamma, 0.05, runs),
           "n_step_2": lambda: td.n_step_sarsa(mdp, gamma, 0.05, 2, runs),
           "n_step_3": lambda: td.n_step_sarsa(mdp, gamma, 0.05, 3, runs),
           "td0": lambda: td.td0_evaluation(mdp, mdp.random_policy(), gamma, 0.05, runs).unsqueeze(-1),
           "n_step_td_2": lambda: td.n_step_td(mdp, mdp.random_policy(), gamma, 0.05, 2, runs).unsqueeze(-1)}
    Q = fns[algo]()
    assert Q[:, :2, 0].mean(0).tolist() == pytest.approx([1 + 2 * gamma, 2.0], abs=1e-3)


def test_n_step_return_by_hand():
    """One episode of the chain with n = 2: the first update uses G = 1 + γ·2 (the episode ends within n)."""
    mdp = chain()
    runs = td.Runs(mdp, torch.tensor([2]), eps_start=0.0, eps_end=0.0, generator=g())
    Q = td.n_step_sarsa(mdp, 0.5, 1.0, 2, runs)  # α = 1: Q becomes the target
    assert Q[0, :2, 0].tolist() == [2.0, 2.0]


@pytest.mark.parametrize("one_step, n_step", [
    (lambda m, r: td.td0_evaluation(m, m.random_policy(), 0.9, 0.1, r),
     lambda m, r: td.n_step_td(m, m.random_policy(), 0.9, 0.1, 1, r)),
    (lambda m, r: td.sarsa(m, 0.9, 0.1, r), lambda m, r: td.n_step_sarsa(m, 0.9, 0.1, 1, r)),
], ids=["td", "sarsa"])
def test_n_step_with_n_1_is_the_one_step_method_bit_for_bit(one_step, n_step):
    mdp = service_dog()
    budgets = torch.tensor([300, 3000]).repeat_interleave(5)
    a = one_step(mdp, td.Runs(mdp, budgets, eps_start=1.0, eps_end=0.01, generator=g(2)))
    b = n_step(mdp, td.Runs(mdp, budgets, eps_start=1.0, eps_end=0.01, generator=g(2)))
    assert torch.equal(a, b)


def test_runs_respect_each_budget():
    mdp = service_dog()
    runs = td.Runs(mdp, torch.tensor([5, 50, 500]), eps_start=1.0, eps_end=0.01, generator=g())
    td.q_learning(mdp, 0.9, 0.1, runs)
    assert runs.t.tolist() == [5, 50, 500]
    assert runs.epsilon.tolist() == pytest.approx([0.01, 0.01, 0.01])


def test_episode_budget_records_first_actions():
    mdp = service_dog()
    runs = td.Runs(mdp, torch.zeros(6), eps_start=0.1, eps_end=0.1, num_episodes=7, generator=g())
    td.q_learning(mdp, 0.9, 0.1, runs)
    assert runs.episodes.tolist() == [7] * 6
    assert (runs.first_states == 0).all()  # every episode starts in room1 ...
    assert (runs.first_actions == mdp.action_names.index("go_to_room2")).all()  # ... whose only action is this


def test_same_seed_same_tables_bit_for_bit():
    mdp = service_dog()
    out = []
    for _ in range(2):
        runs = td.Runs(mdp, torch.full((8,), 300), eps_start=1.0, eps_end=0.01, generator=g(7))
        out.append(td.sarsa(mdp, 0.9, 0.1, runs))
    assert torch.equal(out[0], out[1])
