"""Chapter 5: Q-learning, off-policy TD control (Table 5.3).

    python -m recipes.q_learning                        # service dog, γ 0.9, α 0.01, ε 1 → 0.01, 100 runs × 5 budgets
    python -m recipes.q_learning --env FrozenLake-v1 --gamma 0.99 --num-updates 200000 --alpha 0.1

Expected (book Table 5.3): V = max_a Q reaches V* = {6.2, 8.0, 10, 7.2} by 20000 updates. All 500 runs
step together; about 15 s (the book's code: 11 min 47 s).
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.tabular import td
from recipes.common.config import main
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import (TDControlConfig, budgets_tensor, build_env, mean_over_runs, reference_values,
                                    report_budgets)


@dataclass
class Config(TDControlConfig):
    pass


def control(cfg: TDControlConfig, recipe: str, algorithm, title: str) -> dict:
    """Runs a TD control ``algorithm(mdp, runs) -> Q`` over every budget × run and reports the table."""
    cfg.validate()
    g = seed_everything(cfg.seed)
    mdp = build_env(cfg)
    budgets = budgets_tensor(cfg.num_updates, cfg.num_runs)
    with Run(recipe, cfg, env=cfg.env) as run, run.progress(max(cfg.num_updates), "steps") as bar:
        runs = td.Runs(mdp, budgets, eps_start=cfg.epsilon_start, eps_end=cfg.epsilon_end, generator=g, progress=bar)
        Q = algorithm(mdp, runs)
        means = dict(zip(cfg.num_updates, mean_over_runs(Q, len(cfg.num_updates), cfg.num_runs)))
        run.print(f"{title}, V(s) = max_a Q(s, a), {mdp.name}, γ = {cfg.gamma}, α = {cfg.alpha}, "
                  f"ε {cfg.epsilon_start} → {cfg.epsilon_end}, mean of {cfg.num_runs} runs:")
        return run.finish(**report_budgets(run, mdp, means, label="updates", reference=reference_values(mdp, cfg.gamma)))


def train(cfg: Config) -> dict:
    # Q(S,A) ← Q(S,A) + α [R + γ max_a Q(S',a) − Q(S,A)]   (modules/tabular/td.py: q_learning)
    return control(cfg, "q_learning", lambda mdp, runs: td.q_learning(mdp, cfg.gamma, cfg.alpha, runs), "Q-learning")


if __name__ == "__main__":
    main(Config, train, description=__doc__)
