"""Chapter 5: n-step SARSA (Table 5.4): larger n propagates the reward faster.

    python -m recipes.n_step_sarsa                      # n ∈ {1, 2, 3, 5}, 1000 updates, 100 runs, service dog
    python -m recipes.n_step_sarsa --n 4 --num-updates 1000 10000

Expected (book Table 5.4, 1000 updates): room1 0.29 / 2.09 / 3.83 / 4.18 for n = 1 / 2 / 3 / 5.
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.tabular import td
from modules.tabular.policies import v_from_q
from recipes.common.config import check_int, main
from recipes.common.report import tabular_results, values_table
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import TDControlConfig, budgets_tensor, build_env, mean_over_runs, reference_values
from recipes.common.plots import line_plot


@dataclass
class Config(TDControlConfig):
    n: tuple[int, ...] = (1, 2, 3, 5)
    """n of the n-step return G_{t:t+n}; one table row each"""
    num_updates: tuple[int, ...] = (1000,)
    """budgets: number of updates per run"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "n")


def train(cfg: Config) -> dict:
    cfg.validate()
    g = seed_everything(cfg.seed)
    mdp = build_env(cfg)
    V_star = reference_values(mdp, cfg.gamma)
    results, rows = {}, {}
    budgets = budgets_tensor(cfg.num_updates, cfg.num_runs)
    with Run("n_step_sarsa", cfg, env=cfg.env) as run:
        for n in cfg.n:
            with run.progress(max(cfg.num_updates), f"n={n}") as bar:
                runs = td.Runs(mdp, budgets, eps_start=cfg.epsilon_start, eps_end=cfg.epsilon_end, generator=g,
                               progress=bar)
                Q = td.n_step_sarsa(mdp, cfg.gamma, cfg.alpha, n, runs)
            for budget, Q_mean in zip(cfg.num_updates, mean_over_runs(Q, len(cfg.num_updates), cfg.num_runs)):
                results.setdefault(str(n), {})[str(budget)] = tabular_results(mdp, Q=Q_mean)
                rows[f"n={n}, {budget}"] = v_from_q(Q_mean, mdp.legal)
                run.log({f"V/{s}": v for s, v in results[str(n)][str(budget)]["values"].items()}, step=n)
        rows["V*"] = V_star
        run.print(f"n-step SARSA, V(s) = max_a Q(s, a), {mdp.name}, γ = {cfg.gamma}, α = {cfg.alpha}, "
                  f"mean of {cfg.num_runs} runs:")
        run.print(values_table(mdp, rows, "n, updates"))
        b = str(max(cfg.num_updates))
        states = [s for s in range(mdp.num_states) if not mdp.terminal[s]][:8]
        line_plot(run.dir / "values.png", list(cfg.n),
                  {mdp.state_names[s]: [results[str(n)][b]["values"][mdp.state_names[s]] for n in cfg.n]
                   for s in states},
                  xlabel="n", ylabel=f"V(s) after {b} updates", title=f"n-step SARSA on {mdp.name}",
                  hlines={f"V*({mdp.state_names[s]})": float(V_star[s]) for s in states})
        return run.finish(per_n=results, **results[str(max(cfg.n))][b])


if __name__ == "__main__":
    main(Config, train, description=__doc__)
