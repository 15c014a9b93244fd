"""Learning checks (slow): every DQN-family recipe reaches an evaluation return of 475 on CartPole-v1.

The CPU defaults of recipes/dqn.py, seed 0, stopping at the first evaluation (10 greedy episodes, every
4000 frames) whose mean return reaches 475. Measured on seeds 0-3 (frames at the first evaluation >= 475):
    dqn              28k, 48k, 36k, 36k
    double_dqn       48k, 44k, 36k, 56k
    dueling_dqn      28k, 48k, 36k, 44k
    prioritized_dqn  28k, 52k, 24k, 28k
The budget of 150k frames leaves a margin of 2.7× over the slowest seed (56k); a run that stops early
takes about a minute on one core.
"""

import importlib

import pytest

BUDGET = 150_000


@pytest.mark.slow
@pytest.mark.parametrize("recipe", ["dqn", "double_dqn", "dueling_dqn", "prioritized_dqn"])
def test_reaches_475_on_cartpole(recipe, quiet):
    m = importlib.import_module(f"recipes.{recipe}")
    summary = m.train(m.Config(seed=0, total_frames=BUDGET, stop_return=475, **quiet))
    assert summary["best_eval_return"] >= 475, summary["eval_history"]
    assert summary["frames"] < BUDGET  # stopped because it solved the task, not because the budget ran out
