"""Learning check (slow): a trained policy's evaluation return agrees with its training return.

(Whether each recipe's default run ends solved is tests/recipes/test_final_returns.py.)
"""

import importlib

import pytest


def run(recipe, quiet, **options):
    m = importlib.import_module(f"recipes.{recipe}")
    return m.train(m.Config(seed=0, **options, **quiet))


@pytest.mark.slow
def test_evaluation_agrees_with_training_on_a_trained_policy(quiet):
    """The book's Humanoid logs evaluate at 218 against a training return of 1,880. Here the evaluation env
    uses the training observation statistics, frozen, so a trained PPO policy scores the same in both: the
    deterministic evaluation and the sampled training episodes of the last 20k frames (both at the episode
    maximum on seeds 0-2)."""
    summary = run("ppo", quiet, env="InvertedPendulum-v5", total_frames=102_400, eval_every=20_480)
    train, evaluation = summary["final_train_return"], summary["final_eval_return"]
    assert evaluation >= 900 and train >= 900, (evaluation, train)
    assert abs(evaluation - train) <= 0.05 * max(evaluation, train), (evaluation, train)
