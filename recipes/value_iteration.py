"""Chapter 3: value iteration, V(s) ← max_a [r(s,a) + γ Σ_s' p(s'|s,a) V(s')].

    python -m recipes.value_iteration                   # service dog, γ = 0.9 (what ./run.sh shows)
    python -m recipes.value_iteration --env student --gamma 1

Expected (book ch 3, γ = 0.9): V* = {room1 6.2, room2 8, room3 10, outside 7.2, found_item 0}, Q* as in the
book's table (room2: go_to_room1 3.58, go_to_room3 8.0, go_outside 6.48, ...), the same π* as policy iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.tabular import dp
from recipes.common.config import main
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import DPConfig, build_env, dp_report


@dataclass
class Config(DPConfig):
    pass


def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    mdp = build_env(cfg)
    with Run("value_iteration", cfg, env=cfg.env) as run:
        V, _, sweeps = dp.value_iteration(mdp, cfg.gamma, cfg.theta)
        run.print(f"value iteration converged after {sweeps} sweeps\n")
        return dp_report(run, mdp, V, cfg.gamma, sweeps=sweeps)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
