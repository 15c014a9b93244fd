"""Chapter 2-3 oracles: the book's printed values, exactly (to the book's two decimals)."""

import pytest
import torch

from envs.book_mdps import service_dog, service_dog_mrp, student, student_mrp
from modules.returns import discounted_returns
from modules.tabular import dp

ROOMS = ["room1", "room2", "room3", "outside", "found_item"]


@pytest.mark.parametrize("rewards, G0", [([-1, -1, -1, 10], 4.58), ([-1, 10], 8.0), ([-1, 1, -1, -1, 10], 4.922),
                                         ([1] * 10000, 10.0)])
def test_chapter2_returns(rewards, G0):
    assert float(discounted_returns(rewards, 0.9)[0]) == pytest.approx(G0, abs=1e-9)


def test_returns_stop_at_mask_and_are_batched():
    r = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 5.0]])
    mask = torch.tensor([[True, True, True], [True, True, False]])
    G = discounted_returns(r, 0.5, mask)
    assert G.tolist() == [[1.75, 1.5, 1.0], [1.5, 1.0, 0.0]]


# Book §3, service-dog MRP values by γ (room1, room2, room3, outside); found_item = 10, end = 0.
MRP_TABLE = {0.0: [-1, -1, -1, 1], 0.3: [-1.26, -0.76, 1.35, 1.26], 0.5: [-1.2, -0.2, 2.98, 1.63],
             0.7: [-0.53, 0.98, 4.74, 2.58], 0.9: [2.48, 4.21, 6.96, 6.28], 1.0: [9.84, 11.09, 9.22, 16.09]}


@pytest.mark.parametrize("gamma", list(MRP_TABLE))
def test_service_dog_mrp_values(gamma):
    mrp = service_dog_mrp()
    V, _ = dp.mrp_values(mrp, gamma)
    V_exact = dp.mrp_values_exact(mrp, gamma)
    want = MRP_TABLE[gamma] + [10.0, 0.0]
    assert V.tolist() == pytest.approx(want, abs=0.006)
    assert V_exact.tolist() == pytest.approx(want, abs=0.006)
    assert (V - V_exact).abs().max() < 1e-3


def test_student_mrp_values():
    mrp = student_mrp()
    V = dict(zip(mrp.state_names, dp.mrp_values_exact(mrp, 1.0).tolist()))
    want = {"class1": -12.54, "class2": 1.46, "class3": 4.32, "pub": 0.8, "passed": 10, "facebook": -22.54}
    assert {k: V[k] for k in want} == pytest.approx(want, abs=0.006)


def test_service_dog_random_policy_values_match_linear_solve():
    mdp = service_dog()
    pi = mdp.random_policy()
    V, _ = dp.policy_evaluation(mdp, pi, 0.9)
    assert V.tolist() == pytest.approx([-2.66, -1.85, 3.17, -3.33, 0.0], abs=0.006)
    P_pi, R_pi = torch.einsum("sa,sat->st", pi, mdp.P), (pi * mdp.R).sum(-1)
    exact = torch.linalg.solve(torch.eye(5, dtype=torch.float64) - 0.9 * P_pi, R_pi)
    assert (V - exact).abs().max() < 1e-4


Q_STAR = {("room1", "go_to_room2"): 6.2, ("room2", "go_to_room1"): 3.58, ("room2", "go_to_room3"): 8.0,
          ("room2", "go_outside"): 6.48, ("room3", "go_to_room2"): 5.2, ("room3", "search"): 10.0,
          ("outside", "go_outside"): 4.48, ("outside", "go_inside"): 7.2}
PI_STAR = {"room1": "go_to_room2", "room2": "go_to_room3", "room3": "search", "outside": "go_inside"}


@pytest.mark.parametrize("solver", ["policy_iteration", "value_iteration", "gpi"])
def test_service_dog_optimal_values_q_and_policy(solver):
    mdp = service_dog()
    if solver == "value_iteration":
        V, pi, _ = dp.value_iteration(mdp, 0.9)
    else:
        pi, V, _ = dp.policy_iteration(mdp, 0.9, eval_sweeps=1 if solver == "gpi" else None)
    assert V.tolist() == pytest.approx([6.2, 8.0, 10.0, 7.2, 0.0], abs=1e-3)
    Q = dp.q_from_v(mdp, V, 0.9)
    for (s, a), q in Q_STAR.items():
        assert float(Q[mdp.state_names.index(s), mdp.action_names.index(a)]) == pytest.approx(q, abs=1e-3)
    greedy = {s: mdp.action_names[int(pi[i].argmax())] for i, s in enumerate(mdp.state_names) if s in PI_STAR}
    assert greedy == PI_STAR


# Book §2: V of π* under other discounts (room1, room2, room3, outside)
PI_STAR_BY_GAMMA = {0.0: [-1, -1, 10, 0], 0.3: [-0.4, 2, 10, 0.6], 0.5: [1, 4, 10, 2], 0.7: [3.2, 6, 10, 4.2],
                    1.0: [8, 9, 10, 9]}


@pytest.mark.parametrize("gamma", list(PI_STAR_BY_GAMMA))
def test_pi_star_of_gamma_09_evaluated_at_other_discounts(gamma):
    mdp = service_dog()
    _, pi, _ = dp.value_iteration(mdp, 0.9)
    V, _ = dp.policy_evaluation(mdp, pi, gamma)
    assert V[:4].tolist() == pytest.approx(PI_STAR_BY_GAMMA[gamma], abs=1e-3)


def test_student_mdp_optimal_values_and_policy():
    mdp = student()
    V, pi, _ = dp.value_iteration(mdp, 1.0)
    V = dict(zip(mdp.state_names, V.tolist()))
    assert {k: V[k] for k in ["facebook", "class1", "class2", "class3"]} == pytest.approx(
        {"facebook": 6, "class1": 6, "class2": 8, "class3": 10}, abs=1e-3)
    policy = {s: mdp.action_names[int(pi[i].argmax())] for i, s in enumerate(mdp.state_names) if s != "sleep"}
    assert policy == {"facebook": "quit", "class1": "study", "class2": "study", "class3": "study"}
    pi2, V2, _ = dp.policy_iteration(mdp, 1.0)
    assert torch.equal(pi2, pi)
