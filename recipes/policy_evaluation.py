"""Chapter 3: iterative policy evaluation of a fixed policy on a known MDP.

    python -m recipes.policy_evaluation                 # uniform random policy on the service dog, γ = 0.9
    python -m recipes.policy_evaluation --policy optimal --gamma 0.5

Expected (book ch 3, random policy, γ = 0.9): room1 -2.66, room2 -1.85, room3 3.17, outside -3.33, found 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from modules.tabular import dp
from recipes.common.config import main
from recipes.common.report import q_table, tabular_results, values_table
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import DPConfig, build_env


@dataclass
class Config(DPConfig):
    policy: Literal["random", "optimal"] = "random"
    """π to evaluate: uniform random over legal actions, or the optimal policy (from value iteration)"""


def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    mdp = build_env(cfg)
    pi = mdp.random_policy() if cfg.policy == "random" else dp.value_iteration(mdp, cfg.gamma, cfg.theta)[1]
    with Run("policy_evaluation", cfg, env=cfg.env) as run:
        # V(s) ← Σ_a π(a|s) [r(s,a) + γ Σ_s' p(s'|s,a) V(s')], swept until the change is below θ
        V, sweeps = dp.policy_evaluation(mdp, pi, cfg.gamma, cfg.theta)
        Q = dp.q_from_v(mdp, V, cfg.gamma)
        run.log({f"V/{n}": v for n, v in zip(mdp.state_names, V.tolist())}, step=sweeps)
        run.print(f"V_π of the {cfg.policy} policy on {mdp.name}, γ = {cfg.gamma} ({sweeps} sweeps):")
        run.print(values_table(mdp, {"V_π": V}, ""))
        run.print("\n" + q_table(mdp, Q))
        res = tabular_results(mdp, V=V, Q=Q)
        res.pop("policy")  # the greedy policy of Q_π is not π; the evaluated policy is named in config.json
        return run.finish(sweeps=sweeps, **res)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
