"""Each Part I recipe through train(Config(...)): the book's numbers, learning with measured margins.

Tolerances come from 5 seeds × 100 runs at the same budgets: each is set well above the largest deviation those
seeds showed (the comments say by how much), so a seed change does not fail it and a broken update does.
"""

import json
from pathlib import Path

import pytest

from recipes import (double_q_learning, mc_control, mc_policy_evaluation, mrp_values, n_step_sarsa, policy_evaluation,
                     policy_iteration, q_learning, sarsa, td0_policy_evaluation, value_iteration)

V_STAR = {"room1": 6.2, "room2": 8.0, "room3": 10.0, "outside": 7.2}
V_RANDOM = {"room1": -2.662, "room2": -1.847, "room3": 3.169, "outside": -3.329}
PI_STAR = {"room1": "go_to_room2", "room2": "go_to_room3", "room3": "search", "outside": "go_inside"}


def close(values: dict, want: dict, tol: float) -> bool:
    return all(abs(values[k] - v) <= tol for k, v in want.items())


def test_mrp_values_recipe_reproduces_book_table(quiet):
    s = mrp_values.train(mrp_values.Config(**quiet))
    assert s["returns"] == pytest.approx({"[-1,-1,-1,10]": 4.58, "[-1,10]": 8.0, "[-1,1,-1,-1,10]": 4.922,
                                          "[+1]*10000": 10.0}, abs=1e-6)
    assert close(s["per_gamma"]["0.9"]["values"], {"room1": 2.48, "room2": 4.21, "room3": 6.96, "outside": 6.28}, 0.006)
    assert close(s["per_gamma"]["1.0"]["values_exact"], {"room1": 9.84, "room2": 11.09, "room3": 9.22,
                                                         "outside": 16.09}, 0.006)


def test_student_mrp_through_the_recipe(quiet):
    s = mrp_values.train(mrp_values.Config(env="student-mrp", gammas=(1.0,), **quiet))
    assert close(s["values"], {"class1": -12.54, "class2": 1.46, "class3": 4.32, "pub": 0.8, "facebook": -22.54}, 0.006)


def test_policy_evaluation_recipe(quiet):
    s = policy_evaluation.train(policy_evaluation.Config(**quiet))
    assert close(s["values"], V_RANDOM, 1e-3) and s["values"]["found_item"] == 0.0
    s = policy_evaluation.train(policy_evaluation.Config(policy="optimal", gamma=0.5, **quiet))
    assert close(s["values"], {"room1": 1, "room2": 4, "room3": 10, "outside": 2}, 1e-3)


@pytest.mark.parametrize("module", [policy_iteration, value_iteration])
def test_dp_control_recipes(module, quiet):
    s = module.train(module.Config(**quiet))
    assert close(s["values"], V_STAR, 1e-3) and s["policy"] == PI_STAR
    assert s["q_values"]["room2"] == pytest.approx({"go_to_room1": 3.58, "go_to_room3": 8.0, "go_outside": 6.48},
                                                   abs=1e-3)


def test_policy_and_value_iteration_agree_on_toy_text(tmp_path):
    kw = dict(env="FrozenLake-v1", gamma=0.99, logger="none", quiet=True)
    a = policy_iteration.train(policy_iteration.Config(run_dir=str(tmp_path / "a"), **kw))
    b = value_iteration.train(value_iteration.Config(run_dir=str(tmp_path / "b"), **kw))
    c = policy_iteration.train(policy_iteration.Config(run_dir=str(tmp_path / "c"), eval_sweeps=2, **kw))
    for other in (b, c):
        assert close(a["values"], other["values"], 1e-3)
    assert 0.5 < a["values"]["0"] < 0.6  # slippery 4x4 FrozenLake from the start, γ = 0.99 (≈ 0.542)


def test_deterministic_frozenlake_8x8_by_env_kwargs(quiet):
    s = value_iteration.train(value_iteration.Config(env="FrozenLake-v1",
                                                     env_kwargs=("map_name=8x8", "is_slippery=false"), gamma=0.9,
                                                     **quiet))
    assert s["values"]["0"] == pytest.approx(0.9 ** 13, abs=1e-4)  # the shortest path takes 14 steps


@pytest.mark.slow
def test_mc_policy_evaluation_methods(tmp_path):
    # about three times the largest error over 5 seeds, for each method
    for method, tol in (("first-visit", 0.08), ("every-visit", 0.08)):
        s = mc_policy_evaluation.train(mc_policy_evaluation.Config(method=method, run_dir=str(tmp_path / method),
                                                                   logger="none", quiet=True))
        assert close(s["values"], V_RANDOM, tol), (method, s["values"])
    s = mc_policy_evaluation.train(mc_policy_evaluation.Config(method="incremental", q=True, logger="none", quiet=True,
                                                               run_dir=str(tmp_path / "inc")))
    assert s["q_values"]["room2"] == pytest.approx({"go_to_room1": -4.40, "go_to_room3": 1.852, "go_outside": -2.996},
                                                   abs=0.1)
    assert s["q_values"]["room3"]["search"] == 10.0


def test_mc_control_learns_pi_star(quiet):
    s = mc_control.train(mc_control.Config(num_episodes=(10, 1000), **quiet))
    # over twice the largest gap over the rooms on 5 seeds; outside is rarely visited under GLIE (book: same)
    assert close(s["values"], {k: V_STAR[k] for k in ("room1", "room2", "room3")}, 0.15)
    rooms = ("room1", "room2", "room3")
    assert {k: s["policy"][k] for k in rooms} == {k: PI_STAR[k] for k in rooms}
    assert set(s["per_budget"]) == {"10", "1000"}
    assert s["per_budget"]["10"]["values"]["room1"] < s["values"]["room1"]


def test_td0_policy_evaluation(quiet):
    s = td0_policy_evaluation.train(td0_policy_evaluation.Config(num_updates=(20000,), **quiet))
    assert close(s["values"], V_RANDOM, 0.15)  # about twice the largest error over 5 seeds


def test_n_step_td_policy_evaluation(quiet):
    s = td0_policy_evaluation.train(td0_policy_evaluation.Config(n=3, num_updates=(20000,), **quiet))
    assert close(s["values"], V_RANDOM, 0.4)  # about twice the largest error over 5 seeds


def test_q_learning_reaches_v_star_at_20000_updates(quiet):
    s = q_learning.train(q_learning.Config(num_updates=(20000,), **quiet))
    assert close(s["values"], V_STAR, 0.05), s["values"]  # the bar, far above the error of any seed
    assert s["policy"] == PI_STAR


def test_sarsa(quiet):
    s = sarsa.train(sarsa.Config(num_updates=(20000,), **quiet))
    # on-policy with ε > 0, V stays below V*: the bar is above the largest gap over the rooms on 5 seeds, and
    # outside, far below V* at this budget, is left out
    assert close(s["values"], {k: V_STAR[k] for k in ("room1", "room2", "room3")}, 0.3)
    assert s["policy"] == PI_STAR


def test_n_step_sarsa_larger_n_is_closer_to_v_star(quiet):
    s = n_step_sarsa.train(n_step_sarsa.Config(**quiet))
    err = [sum(abs(s["per_n"][str(n)]["1000"]["values"][k] - v) for k, v in V_STAR.items()) for n in (1, 2, 3, 5)]
    # each step of n must cut the error by a margin well under the smallest step seen over 5 seeds (3 → 5)
    assert all(err[i + 1] < err[i] - 0.2 for i in range(3)), err


@pytest.mark.parametrize("env, gap", [("max-bias", 0.3), ("casino", 0.1)])
def test_double_q_has_smaller_maximisation_bias(env, gap, quiet):
    s = double_q_learning.train(double_q_learning.Config(env=env, num_runs=500, **quiet))
    q, dq = s["biased_fraction"]["Q-learning"], s["biased_fraction"]["Double Q-learning"]
    # first 30 episodes, 4 seeds × 500 runs: max-bias 0.85 vs 0.36, casino 0.51-0.53 vs 0.31-0.33
    assert sum(dq[:30]) / 30 < sum(q[:30]) / 30 - gap
    assert sum(dq[-50:]) < sum(q[-50:])
    assert s["optimal_fraction"] == pytest.approx(0.05)
    assert (Path(quiet["run_dir"]) / "biased.png").stat().st_size > 1000


def test_same_seed_same_summary_bit_for_bit(tmp_path):
    runs = []
    for i in range(2):
        cfg = sarsa.Config(num_updates=(300, 600), num_runs=10, seed=3, run_dir=str(tmp_path / str(i)),
                           logger="none", quiet=True)
        sarsa.train(cfg)
        runs.append(json.loads((tmp_path / str(i) / "summary.json").read_text()))
    for r in runs:
        r.pop("wall_time_s")
    assert runs[0] == runs[1]
    other = sarsa.train(sarsa.Config(num_updates=(300, 600), num_runs=10, seed=4, run_dir=str(tmp_path / "o"),
                                     logger="none", quiet=True))
    assert other["values"] != runs[0]["values"]


def test_multi_budget_recipes_write_a_values_plot(quiet):
    s = td0_policy_evaluation.train(td0_policy_evaluation.Config(num_updates=(100, 300), num_runs=5, **quiet))
    assert set(s["per_budget"]) == {"100", "300"}
    assert (Path(quiet["run_dir"]) / "values.png").stat().st_size > 1000


def test_toy_text_q_learning_finds_the_path(quiet):
    s = q_learning.train(q_learning.Config(env="FrozenLake-v1", env_kwargs=("is_slippery=false",), gamma=0.9,
                                           alpha=0.5, num_updates=(4000,), num_runs=10, **quiet))
    policy, state = s["policy"], 0
    for _ in range(6):  # follow the greedy policy on the 4x4 grid: it must reach the goal (15) in 6 moves
        move = {"left": -1, "down": 4, "right": 1, "up": -4}[policy[str(state)]]
        state += move
    assert state == 15


@pytest.mark.slow
def test_blackjack_monte_carlo(tmp_path):
    kw = dict(env="Blackjack-v1", gamma=1.0, num_runs=20, logger="none", quiet=True)
    s = mc_policy_evaluation.train(mc_policy_evaluation.Config(num_episodes=(200,), run_dir=str(tmp_path / "e"), **kw))
    assert all(-1.0 <= v <= 1.0 for v in s["values"].values()) and len(s["values"]) > 100
    c = mc_control.train(mc_control.Config(num_episodes=(3000,), run_dir=str(tmp_path / "c"), **kw))
    # with 21 the player must stick: hitting surely busts, and every run has met that state often
    assert c["policy"]["21,10,0"] == "stick"
