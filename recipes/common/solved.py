"""The return at which a task counts as solved: what benchmarks/final_returns.py reports each run against and
what the learning checks of tests/recipes/test_final_returns.py assert."""

from __future__ import annotations

# CartPole: gymnasium's threshold; InvertedPendulum: 900 of 1000.
SOLVED = {"CartPole-v1": 475.0, "InvertedPendulum-v5": 900.0}


def threshold(recipe: str, env: str) -> float:
    """The task's threshold, the same for every recipe (linear MC control too, since issue 9: it once had 400)."""
    return SOLVED[env]
