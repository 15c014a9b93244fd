"""Chapter 5: TD(0) policy evaluation of the uniform random policy (Table 5.1), and n-step TD with --n.

    python -m recipes.td0_policy_evaluation             # service dog, γ 0.9, α 0.01, 100 runs × 5 budgets
    python -m recipes.td0_policy_evaluation --q --num-updates 50000
    python -m recipes.td0_policy_evaluation --n 3       # n-step TD: G_{t:t+n} = R_{t+1} + … + γ^n V(S_{t+n})

Expected (book, 50000 updates, mean of 100 runs): room1 -2.65, room2 -1.85, room3 3.15, outside -3.34
(exact V_π: -2.66, -1.85, 3.17, -3.33).
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.tabular import td
from recipes.common.config import check_int, check_positive, main
from envs.errors import ConfigError
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import (SamplingConfig, budgets_tensor, build_env, mean_over_runs, reference_values,
                                    report_budgets)


@dataclass
class Config(SamplingConfig):
    num_updates: tuple[int, ...] = (100, 1000, 10000, 20000, 50000)
    """budgets: number of updates per run; one table row each"""
    alpha: float = 0.01
    """learning rate α > 0"""
    q: bool = False
    """estimate Q_π(s, a) with TD(0) on (S, A, R, S', A') instead of V_π(s)"""
    n: int = 1
    """n of the n-step TD return G_{t:t+n} (1 is TD(0)); for V_π only"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_updates")
        check_positive(self, "alpha")
        check_int(self, "n")
        if self.q and self.n > 1:
            raise ConfigError("n", self.n, "n-step TD estimates V_π only: use --n 1 with --q")


def train(cfg: Config) -> dict:
    cfg.validate()
    g = seed_everything(cfg.seed)
    mdp = build_env(cfg)
    pi = mdp.random_policy()
    budgets = budgets_tensor(cfg.num_updates, cfg.num_runs)  # every run of every budget steps together
    with Run("td0_policy_evaluation", cfg, env=cfg.env) as run, run.progress(max(cfg.num_updates), "steps") as bar:
        runs = td.Runs(mdp, budgets, generator=g, progress=bar)
        if cfg.q:
            table = td.td0_evaluation_q(mdp, pi, cfg.gamma, cfg.alpha, runs)
        elif cfg.n == 1:
            table = td.td0_evaluation(mdp, pi, cfg.gamma, cfg.alpha, runs)  # V(S) ← V(S) + α [R + γ V(S') − V(S)]
        else:
            table = td.n_step_td(mdp, pi, cfg.gamma, cfg.alpha, cfg.n, runs)  # V(S_t) ← V(S_t) + α [G_{t:t+n} − V(S_t)]
        means = dict(zip(cfg.num_updates, mean_over_runs(table, len(cfg.num_updates), cfg.num_runs)))
        method = "TD(0)" if cfg.n == 1 else f"{cfg.n}-step TD"
        run.print(f"{method} estimate of {'Q' if cfg.q else 'V'}_π, random policy, {mdp.name}, γ = {cfg.gamma}, "
                  f"α = {cfg.alpha}, mean of {cfg.num_runs} runs:")
        return run.finish(**report_budgets(run, mdp, means, label="updates", ref_name="V_π",
                                           reference=reference_values(mdp, cfg.gamma, pi)))


if __name__ == "__main__":
    main(Config, train, description=__doc__)
