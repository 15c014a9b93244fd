"""Learning checks (slow): a default run of each learning recipe of Parts II-III ends solved.

What is asserted is what a user keeps: ``final_eval_return``, the mean of 10 deterministic episodes of the
network the run ends with, at the recipe's default budget, against the task's threshold (CartPole-v1 475,
InvertedPendulum-v5 900; benchmarks/final_returns.py: SOLVED). Each run here evaluates only at its end
(``eval_every = total_frames``): evaluation never touches the training RNG, so the final network is the one a
default run ends with, bit for bit; only the start states of the final evaluation's episodes differ.

The seeds were measured with ``python -m benchmarks.final_returns`` (final evaluation per seed, README tables).
CI has time for one run per recipe: recipe i of CASES runs seed i mod 5, a fixed rotation, so the seeds tested
cover 0-4 and none was picked for its result.
"""

import importlib

import pytest

from benchmarks.final_returns import SOLVED

# recipe, env: final evaluation returns measured on seeds 0-4 (the defaults; README, "final returns")
CASES = {
    ("linear_q", "CartPole-v1"): None,
    ("linear_mc", "CartPole-v1"): None,
    ("dqn", "CartPole-v1"): None,
    ("double_dqn", "CartPole-v1"): None,
    ("prioritized_dqn", "CartPole-v1"): None,
    ("dueling_dqn", "CartPole-v1"): None,
    ("reinforce", "CartPole-v1"): None,
    ("reinforce_baseline", "CartPole-v1"): None,
    ("actor_critic", "CartPole-v1"): None,
    ("ppo", "CartPole-v1"): None,
    ("actor_critic_continuous", "InvertedPendulum-v5"): None,
}
THRESHOLD = {("linear_mc", "CartPole-v1"): None}  # the linear recipes' own thresholds, where not the task's
ROTATION = [(recipe, env, i % 5) for i, (recipe, env) in enumerate(CASES)]


@pytest.mark.slow
@pytest.mark.parametrize("recipe, env, seed", ROTATION, ids=[f"{r}-{e}-seed{s}" for r, e, s in ROTATION])
def test_a_default_run_ends_solved(recipe, env, seed, quiet):
    m = importlib.import_module(f"recipes.{recipe}")
    total = m.Config(env=env).total_frames  # the default budget, as a user's run
    s = m.train(m.Config(env=env, seed=seed, eval_every=total, **quiet))
    target = THRESHOLD.get((recipe, env)) or SOLVED[env]
    assert s["frames"] == total
    assert s["final_eval_return"] >= target, (s["final_eval_return"], CASES[recipe, env])
