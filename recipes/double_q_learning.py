"""Chapter 5: Double Q-learning against Q-learning's maximisation bias (book fig 5.8 and S&B fig 6.5).

    python -m recipes.double_q_learning                 # max-bias MDP: 1000 runs × 300 episodes, α 0.1, ε 0.1, γ 1
    python -m recipes.double_q_learning --env casino    # casino MDP: 1000 runs × 500 episodes, α 0.02

Plots (biased.png) how often each method takes a sub-optimal action at the start of an episode (go_left
in max-bias, go_right in the casino), against the ε-greedy optimum (ε/2 = 0.05). Expected: Q-learning
peaks far above it early on; Double Q-learning stays near it. A few seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from modules.tabular import dp, td
from recipes.common.config import TabularConfig, check_int, check_positive, check_unit, main
from recipes.common.plots import line_plot
from recipes.common.report import format_table, tabular_results
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import build_env

BOOK_SETTINGS = {"max-bias": {"alpha": 0.1, "num_episodes": 300}, "casino": {"alpha": 0.02, "num_episodes": 500}}


@dataclass
class Config(TabularConfig):
    env: str = "max-bias"
    """environment (max-bias or casino for the book's experiments; any finite MDP with a model works)"""
    gamma: float = 1.0
    """discount factor γ in [0, 1]"""
    num_runs: int = 1000
    """independent runs averaged in the curves"""
    num_episodes: int | None = None
    """episodes per run (default: the book's, 300 for max-bias and 500 for casino; 300 otherwise)"""
    alpha: float | None = None
    """learning rate α > 0 (default: the book's, 0.1 for max-bias and 0.02 for casino; 0.1 otherwise)"""
    epsilon: float = 0.1
    """ε of the ε-greedy behaviour policy (constant), in [0, 1]"""

    def validate(self) -> None:
        super().validate()
        check_int(self, "num_runs")
        check_unit(self, "epsilon")
        if self.num_episodes is not None:
            check_int(self, "num_episodes")
        if self.alpha is not None:
            check_positive(self, "alpha")


def train(cfg: Config) -> dict:
    cfg.validate()
    g = seed_everything(cfg.seed)
    mdp = build_env(cfg)
    book = BOOK_SETTINGS.get(cfg.env, {"alpha": 0.1, "num_episodes": 300})
    alpha = cfg.alpha if cfg.alpha is not None else book["alpha"]
    num_episodes = cfg.num_episodes if cfg.num_episodes is not None else book["num_episodes"]
    # The biased actions: those whose true value Q*(s, a) is below V*(s), from the model by value iteration.
    V_star, _, _ = dp.value_iteration(mdp, cfg.gamma)
    Q_star = dp.q_from_v(mdp, V_star, cfg.gamma)
    suboptimal = mdp.legal & (Q_star < V_star.unsqueeze(-1) - 1e-9)
    curves, tables = {}, {}
    with Run("double_q_learning", cfg, env=cfg.env, extra_config={"alpha_used": alpha,
                                                                     "num_episodes_used": num_episodes}) as run:
        for name, double in (("Q-learning", False), ("Double Q-learning", True)):
            runs = td.Runs(mdp, torch.zeros(cfg.num_runs), eps_start=cfg.epsilon, eps_end=cfg.epsilon,
                           num_episodes=num_episodes, generator=g)
            tables[name] = td.q_learning(mdp, cfg.gamma, alpha, runs, double=double).mean(0)
            biased = suboptimal[runs.first_states, runs.first_actions]  # [runs, episodes]
            curves[name] = biased.double().mean(0).tolist()  # fraction of runs, per episode
        start = runs.first_states[0, 0]
        optimum = cfg.epsilon * float(suboptimal[start].sum()) / float(mdp.legal[start].sum())
        for i in range(num_episodes):
            run.log({f"biased/{k}": v[i] for k, v in curves.items()}, step=i + 1)
        line_plot(run.dir / "biased.png", list(range(1, num_episodes + 1)), curves, xlabel="episodes",
                  ylabel=f"fraction of sub-optimal actions from {mdp.state_names[start]}",
                  title=f"Maximisation bias on {mdp.name} ({cfg.num_runs} runs)",
                  hlines={"optimal (ε-greedy)": optimum})
        early = max(1, num_episodes // 10)
        rows = [[k, max(v), sum(v[:early]) / early, sum(v[-early:]) / early] for k, v in curves.items()]
        run.print(f"Sub-optimal first actions on {mdp.name}, α = {alpha}, ε = {cfg.epsilon}, {cfg.num_runs} runs "
                  f"(optimal ε-greedy: {optimum:.3f}):")
        run.print(format_table(["method", "peak", f"first {early} ep.", f"last {early} ep."], rows, digits=3))
        return run.finish(
            biased_fraction=curves, optimal_fraction=optimum,
            peak_biased_fraction={k: max(v) for k, v in curves.items()},
            q_learning=tabular_results(mdp, Q=tables["Q-learning"]),
            **tabular_results(mdp, Q=tables["Double Q-learning"]),
        )


if __name__ == "__main__":
    main(Config, train, description=__doc__)
