"""Chapter 4: on-policy first-visit Monte Carlo control with ε-soft policies and GLIE ε = 1/i (Table 4.3).

    python -m recipes.mc_control                        # service dog, 10 / 100 / 1000 / 10000 episodes × 100 runs
    python -m recipes.mc_control --env Blackjack-v1 --gamma 1 --num-episodes 100000 --num-runs 10

Expected (book Table 4.3, γ = 0.9, 10000 episodes): room1 6.19, room2 8.0, room3 10, outside ≈ 3 (rarely
visited under GLIE, so far below V* = 7.2). Budgets are prefixes of one run of max(num_episodes) episodes,
which has the same distribution as separate runs.
"""

from __future__ import annotations

from dataclasses import dataclass

from envs.finite_mdp import FiniteMDP
from modules.tabular import mc
from recipes.common.config import check_int, check_unit, main
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import SamplingConfig, build_env, reference_values, report_budgets


@dataclass
class Config(SamplingConfig):
    num_episodes: tuple[int, ...] = (10, 100, 1000, 10000)
    """budgets: episodes per run; one table row each"""
    epsilon: float = 1.0
    """ε₀ of the first improvement, in [0, 1]; afterwards ε = 1/i (GLIE)"""
    every_visit: bool = False
    """update Q after every visit of (s, a) in an episode, not only the first"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_episodes")
        check_unit(self, "epsilon")


def train(cfg: Config) -> dict:
    cfg.validate()
    g = seed_everything(cfg.seed)
    env = build_env(cfg, need_model=False, n_envs=cfg.num_runs)
    with Run("mc_control", cfg, env=cfg.env) as run, run.progress(max(cfg.num_episodes), "episodes") as bar:
        results = mc.mc_control(env, cfg.gamma, list(cfg.num_episodes), cfg.num_runs, epsilon=cfg.epsilon,
                                first_visit=not cfg.every_visit, max_steps=cfg.max_episode_steps, generator=g,
                                progress=bar)
        means = {b: Q.mean(0) for b, (Q, N) in results.items()}  # the book averages Q over runs, V = max_a Q
        visits = results[max(results)][1].sum((0, 2))
        run.print(f"MC control, V(s) = max_a Q(s, a), {env.name}, γ = {cfg.gamma}, mean of {cfg.num_runs} runs:")
        model = isinstance(env, FiniteMDP)
        summary = report_budgets(run, env, means, label="episodes", visited=None if model else visits > 0,
                                 reference=reference_values(env, cfg.gamma) if model else None)
        summary["visits"] = {env.state_names[s]: float(visits[s]) / cfg.num_runs
                             for s in range(env.num_states) if visits[s] > 0}
        return run.finish(**summary)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
