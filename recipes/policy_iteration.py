"""Chapter 3: policy iteration (and generalised policy iteration with --eval-sweeps k).

    python -m recipes.policy_iteration                  # service dog, γ = 0.9
    python -m recipes.policy_iteration --eval-sweeps 1 --env FrozenLake-v1 --gamma 0.99

Expected (book ch 3, γ = 0.9): V* = {room1 6.2, room2 8, room3 10, outside 7.2, found_item 0};
π* = {room1: go_to_room2, room2: go_to_room3, room3: search, outside: go_inside}.
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.tabular import dp
from recipes.common.config import check_int, main
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import DPConfig, build_env, dp_report


@dataclass
class Config(DPConfig):
    eval_sweeps: int | None = None
    """truncate each policy evaluation to k sweeps (generalised policy iteration); default: evaluate fully"""

    def validate(self) -> None:
        super().validate()
        if self.eval_sweeps is not None:
            check_int(self, "eval_sweeps")


def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    mdp = build_env(cfg)
    with Run("policy_iteration", cfg, env=cfg.env) as run:
        # π_0 = uniform random; repeat: V ← evaluate(π), π ← greedy(V), until π is stable
        pi, V, iterations = dp.policy_iteration(mdp, cfg.gamma, cfg.theta, eval_sweeps=cfg.eval_sweeps)
        run.print(f"policy iteration converged after {iterations} improvements\n")
        return dp_report(run, mdp, V, cfg.gamma, iterations=iterations)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
