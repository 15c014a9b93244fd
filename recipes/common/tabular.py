"""What the Part I recipes share: building the environment, sampling configs, the TD control loop over budgets,
and book-style reports."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from envs.factory import check_mdp, make_finite_env, parse_env_kwargs
from envs.finite_mdp import FiniteMDP
from modules.tabular import dp, td
from modules.tabular.policies import v_from_q
from recipes.common.config import TabularConfig, check_int, check_positive, check_unit
from recipes.common.plots import line_plot
from recipes.common.report import policy_line, q_table, tabular_results, values_table
from recipes.common.run import Run
from recipes.common.seeding import seed_everything


@dataclass
class DPConfig(TabularConfig):
    """Options of the dynamic-programming recipes."""

    theta: float = 1e-5
    """θ: sweeps stop when no value changes by more than this (the book's delta_threshold)"""

    def validate(self) -> None:
        super().validate()
        check_positive(self, "theta")


@dataclass
class SamplingConfig(TabularConfig):
    """Options of the sampling (MC and TD) recipes."""

    num_runs: int = 100
    """independent runs averaged in the results (the book uses 100)"""
    max_episode_steps: int = 1000
    """episodes still running after this many steps are cut (MC) — a guard against policies that never terminate"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_runs")
        check_int(self, "max_episode_steps")


@dataclass
class TDControlConfig(SamplingConfig):
    """Options of the TD control recipes (Tables 5.2-5.4 settings by default)."""

    num_updates: tuple[int, ...] = (100, 1000, 10000, 20000, 50000)
    """budgets: number of updates per run; one row of the table per budget"""
    alpha: float = 0.01
    """learning rate α > 0"""
    epsilon_start: float = 1.0
    """ε of the ε-greedy policy at the first update, in [0, 1]"""
    epsilon_end: float = 0.01
    """ε after the last update (linear decay over each budget), in [0, 1]"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_updates")
        check_positive(self, "alpha")
        check_unit(self, "epsilon_start")
        check_unit(self, "epsilon_end")


def build_env(cfg, *, mrp: bool | None = False, need_model: bool = True, n_envs: int = 1):
    """The environment of ``cfg.env``; ConfigError for unknown names or an unsuitable kind."""
    env = make_finite_env(cfg.env, parse_env_kwargs(cfg.env_kwargs), need_model=need_model, n_envs=n_envs,
                          seed=cfg.seed)
    if isinstance(env, FiniteMDP):
        check_mdp(env, mrp=mrp)
    return env


def budgets_tensor(budgets: tuple[int, ...], num_runs: int) -> torch.Tensor:
    """[B] budgets for B = len(budgets) × num_runs rows: rows k·R … (k+1)·R − 1 use budgets[k]."""
    return torch.tensor(budgets, dtype=torch.int64).repeat_interleave(num_runs)


def mean_over_runs(table: torch.Tensor, num_budgets: int, num_runs: int) -> torch.Tensor:
    """[num_budgets · R, ...] → [num_budgets, ...], the mean over the R runs of each budget."""
    return table.view(num_budgets, num_runs, *table.shape[1:]).mean(1)


def reference_values(env, gamma: float, pi: torch.Tensor | None = None) -> torch.Tensor | None:
    """V* (or V_π) by dynamic programming, for the dashed lines of the plots; None without a model."""
    if not isinstance(env, FiniteMDP):
        return None
    if pi is None:
        return dp.value_iteration(env, gamma)[0]
    return dp.policy_evaluation(env, pi, gamma)[0]


def report_budgets(run: Run, env, tables: dict, *, label: str, reference: torch.Tensor | None,
                   ref_name: str = "V*", visited: torch.Tensor | None = None) -> dict:
    """Prints the book's table (one row per budget), logs it, plots V(s) against the budget.

    ``tables`` maps each budget to V [S] or Q [S, A] (already averaged over runs). Returns the
    summary fields: ``per_budget`` and, for the largest budget, ``values``/``q_values``/``policy``.
    """
    per_budget, rows = {}, {}
    for budget, table in tables.items():
        is_q = table.dim() == 2
        res = tabular_results(env, Q=table, states=visited) if is_q else tabular_results(env, V=table, states=visited)
        per_budget[str(budget)] = res
        V = v_from_q(table, env.legal) if is_q else table
        rows[str(budget)] = V
        run.log({f"V/{env.state_names[s]}": float(V[s]) for s in range(min(env.num_states, 50))}, step=int(budget))
    if reference is not None:
        rows[ref_name] = reference
    run.print(values_table(env, rows, label))
    states = [s for s in range(env.num_states) if not env.terminal[s]][:8]
    if len(tables) > 1:
        xs = [int(b) for b in tables]
        line_plot(run.dir / "values.png", xs, {env.state_names[s]: [float(rows[str(b)][s]) for b in tables]
                                               for s in states},
                  xlabel=label, ylabel="V(s), mean over runs", title=f"{run.recipe} on {env.name}", logx=True,
                  hlines={f"{ref_name}({env.state_names[s]})": float(reference[s]) for s in states}
                  if reference is not None else None)
    last = per_budget[str(max(tables, key=int))]
    return {"per_budget": per_budget, **last}



def td_control(cfg: TDControlConfig, recipe: str, algorithm, title: str) -> dict:
    """Runs a TD control ``algorithm(mdp, runs) -> Q`` over every budget × run and reports the table
    (SARSA, Q-learning)."""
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
        reference = reference_values(mdp, cfg.gamma)
        return run.finish(**report_budgets(run, mdp, means, label="updates", reference=reference))


def dp_report(run: Run, mdp, V, gamma: float, **extra) -> dict:
    """Prints V*, Q* and π* as the book does and writes summary.json (policy and value iteration)."""
    Q = dp.q_from_v(mdp, V, gamma)
    run.print(f"V* of {mdp.name}, γ = {gamma}:")
    run.print(values_table(mdp, {"V*": V}, ""))
    run.print("\n" + q_table(mdp, Q) + "\n\n" + policy_line(mdp, Q))
    run.log({f"V/{n}": v for n, v in zip(mdp.state_names, V.tolist())}, step=0)
    return run.finish(**extra, **tabular_results(mdp, V=V, Q=Q))
