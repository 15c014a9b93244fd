"""Learning checks (slow): the policy-gradient recipes reach 475 on CartPole-v1 and 900 on InvertedPendulum-v5,
and a trained policy's evaluation return agrees with its training return.

CPU defaults of each recipe, seed 0, stopping at the first evaluation (10 deterministic episodes) whose mean
return reaches the target. Measured (frames at the first evaluation >= target, evaluations every 10k frames; 10,240 on InvertedPendulum):
    CartPole-v1, 475
        reinforce                 60k, 71k, 100k, 50k             (seeds 0-3)
        reinforce_baseline        60k, 50k, 60k, 60k              (seeds 0-3)
        actor_critic              40k, 30k, 20k, 80k              (seeds 0-3)
        ppo                       20k, 10k, 20k, 10k              (seeds 0-3)
    InvertedPendulum-v5, 900
        actor_critic_continuous   82k, 82k, 133k, 82k             (seeds 0-3)
        ppo                       20k, 10k, 10k                   (seeds 0-2; MuJoCo CPU settings)
(Before the MLPs had orthogonal init and log σ started at −0.5: reinforce_baseline needed up to 201k on
seeds 0-5 and actor_critic_continuous 130k-160k.)
Budgets leave a margin of at least 2.2× over the slowest seed measured; each run takes 10-70 s on one core.
"""

import importlib

import pytest

CARTPOLE = {"reinforce": 300_000, "reinforce_baseline": 300_000, "actor_critic": 300_000, "ppo": 100_000}
PENDULUM = {"actor_critic_continuous": 300_000, "ppo": 100_000}


def run(recipe, quiet, **options):
    m = importlib.import_module(f"recipes.{recipe}")
    return m.train(m.Config(seed=0, **options, **quiet))


@pytest.mark.slow
@pytest.mark.parametrize("recipe", list(CARTPOLE))
def test_reaches_475_on_cartpole(recipe, quiet):
    budget = CARTPOLE[recipe]
    summary = run(recipe, quiet, total_frames=budget, eval_every=10_000, stop_return=475)
    assert summary["best_eval_return"] >= 475, summary["eval_history"]
    assert summary["frames"] < budget  # stopped because it solved the task, not because the budget ran out


@pytest.mark.slow
@pytest.mark.parametrize("recipe", list(PENDULUM))
def test_reaches_900_on_inverted_pendulum(recipe, quiet):
    budget = PENDULUM[recipe]
    summary = run(recipe, quiet, env="InvertedPendulum-v5", total_frames=budget, eval_every=10_240,
                  stop_return=900)
    assert summary["best_eval_return"] >= 900, summary["eval_history"]
    assert summary["frames"] < budget


@pytest.mark.slow
def test_evaluation_agrees_with_training_on_a_trained_policy(quiet):
    """The book's Humanoid logs evaluate at 218 against a training return of 1,880. Here the evaluation env
    uses the training observation statistics, frozen, so a trained PPO policy scores the same in both: the
    deterministic evaluation and the sampled training episodes of the last 20k frames (measured on seeds 0-2:
    1000 and 1000 on each)."""
    summary = run("ppo", quiet, env="InvertedPendulum-v5", total_frames=102_400, eval_every=20_480)
    train, evaluation = summary["final_train_return"], summary["final_eval_return"]
    assert evaluation >= 900 and train >= 900, (evaluation, train)
    assert abs(evaluation - train) <= 0.05 * max(evaluation, train), (evaluation, train)
