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
from recipes.common.report import policy_line, q_table, tabular_results, values_table
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.tabular import DPConfig, build_env


@dataclass
class Config(DPConfig):
    eval_sweeps: int | None = None
    """truncate each policy evaluation to k sweeps (generalised policy iteration); default: evaluate fully"""

    def validate(self) -> None:
        super().validate()
        if self.eval_sweeps is not None:
            check_int(self, "eval_sweeps")


def report(run: Run, mdp, V, gamma: float, **extra) -> dict:
    """Prints V*, Q* and π* as the book does and writes summary.json (shared with value_iteration)."""
    Q = dp.q_from_v(mdp, V, gamma)
    run.print(f"V* of {mdp.name}, γ = {gamma}:")
    run.print(values_table(mdp, {"V*": V}, ""))
    run.print("\n" + q_table(mdp, Q) + "\n\n" + policy_line(mdp, Q))
    run.log({f"V/{n}": v for n, v in zip(mdp.state_names, V.tolist())}, step=0)
    return run.finish(**extra, **tabular_results(mdp, V=V, Q=Q))


def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    mdp = build_env(cfg)
    with Run("policy_iteration", cfg, env=cfg.env) as run:
        # π_0 = uniform random; repeat: V ← evaluate(π), π ← greedy(V), until π is stable
        pi, V, iterations = dp.policy_iteration(mdp, cfg.gamma, cfg.theta, eval_sweeps=cfg.eval_sweeps)
        run.print(f"policy iteration converged after {iterations} improvements\n")
        return report(run, mdp, V, cfg.gamma, iterations=iterations)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
