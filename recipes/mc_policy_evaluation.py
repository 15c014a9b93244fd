"""Chapter 4: Monte Carlo policy evaluation, first-visit, every-visit or incremental (Tables 4.1-4.2).

    python -m recipes.mc_policy_evaluation                      # random policy, service dog, 2000 episodes × 100 runs
    python -m recipes.mc_policy_evaluation --method incremental --q     # incremental MC for Q_π
    python -m recipes.mc_policy_evaluation --env Blackjack-v1 --gamma 1 --num-episodes 10000

Expected (book ch 4, γ = 0.9, mean of 100 runs): first-visit room1 -2.68, room2 -1.86, room3 3.13, outside -3.35
(exact V_π: -2.66, -1.85, 3.17, -3.33).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from envs.finite_mdp import FiniteMDP
from modules.tabular import mc
from recipes.common.config import check_int, main
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import SamplingConfig, build_env, reference_values, report_budgets


@dataclass
class Config(SamplingConfig):
    method: Literal["first-visit", "every-visit", "incremental"] = "first-visit"
    """average of returns after first visits, after every visit, or the incremental running mean V ← V + (G − V)/N"""
    num_episodes: tuple[int, ...] = (2000,)
    """budgets: episodes per run; one table row each"""
    q: bool = False
    """estimate Q_π(s, a) instead of V_π(s)"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_episodes")


def train(cfg: Config) -> dict:
    cfg.validate()
    g = seed_everything(cfg.seed)
    env = build_env(cfg, need_model=False, n_envs=cfg.num_runs)
    pi = env.random_policy()  # π: uniform over legal actions
    model = isinstance(env, FiniteMDP)
    with Run("mc_policy_evaluation", cfg, env=cfg.env) as run, run.progress(max(cfg.num_episodes), "episodes") as bar:
        tables = mc.mc_evaluation(env, pi, cfg.gamma, list(cfg.num_episodes), cfg.num_runs, method=cfg.method, q=cfg.q,
                                  episodes_per_batch=max(1, 4000 // cfg.num_runs) if model else 1,
                                  max_steps=cfg.max_episode_steps, generator=g, progress=bar)
        means = {b: table.mean(0) for b, (table, _) in tables.items()}
        visits = tables[max(tables)][1].reshape(cfg.num_runs, env.num_states, -1).sum((0, 2))
        visited = None if model else visits > 0  # a model-free env lists only the states it has seen
        run.print(f"MC ({cfg.method}) estimate of {'Q' if cfg.q else 'V'}_π, random policy, {env.name}, "
                  f"γ = {cfg.gamma}, mean of {cfg.num_runs} runs:")
        return run.finish(**report_budgets(run, env, means, label="episodes", visited=visited,
                                           reference=reference_values(env, cfg.gamma, pi) if model else None,
                                           ref_name="V_π"))


if __name__ == "__main__":
    main(Config, train, description=__doc__)
