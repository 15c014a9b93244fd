"""Chapters 2-3: state values of a Markov reward process, by iterating the Bellman equation and exactly.

    python -m recipes.mrp_values                        # service-dog MRP, γ ∈ {0, .3, .5, .7, .9, 1}
    python -m recipes.mrp_values --env student-mrp --gammas 1

Expected (book ch 3, service dog, γ = 0.9): room1 2.48, room2 4.21, room3 6.96, outside 6.28, found_item 10.
Also prints the discounted returns G_0 of the book's chapter-2 reward sequences. Runs in well under a second.
"""

from __future__ import annotations

from dataclasses import dataclass

from modules.returns import discounted_returns
from modules.tabular import dp
from recipes.common.config import check_unit, main
from recipes.common.run import Run
from recipes.common.seeding import seed_everything
from recipes.common.report import values_table
from recipes.common.tabular import DPConfig, build_env

# Chapter 2's example episodes (rewards R_1, R_2, …) and their returns at γ = 0.9: 4.58, 8.0, 4.922, 10.0
CH2_EPISODES = {"[-1,-1,-1,10]": [-1, -1, -1, 10], "[-1,10]": [-1, 10], "[-1,1,-1,-1,10]": [-1, 1, -1, -1, 10],
                "[+1]*10000": [1] * 10000}


@dataclass
class Config(DPConfig):
    env: str = "service-dog-mrp"
    """a Markov reward process: service-dog-mrp or student-mrp"""
    gammas: tuple[float, ...] = (0.0, 0.3, 0.5, 0.7, 0.9, 1.0)
    """discount factors γ in [0, 1]; one table row each"""
    gamma: float | None = None
    """a single discount factor γ in [0, 1], instead of --gammas"""

    def validate(self) -> None:
        super().validate()
        check_unit(self, "gammas")


def train(cfg: Config) -> dict:
    cfg.validate()
    seed_everything(cfg.seed)
    mrp = build_env(cfg, mrp=True)
    with Run("mrp_values", cfg, env=cfg.env) as run:
        returns = {name: float(discounted_returns(r, 0.9)[0]) for name, r in CH2_EPISODES.items()}
        run.print("Chapter 2, returns G_0 at γ = 0.9: " + ", ".join(f"{k} → {v:.3f}" for k, v in returns.items()))
        per_gamma, rows = {}, {}
        gammas = cfg.gammas if cfg.gamma is None else (cfg.gamma,)
        for gamma in gammas:
            V, sweeps = dp.mrp_values(mrp, gamma, cfg.theta)  # V ← R + γ P V
            V_exact = dp.mrp_values_exact(mrp, gamma)  # V = (I − γ P)⁻¹ R
            per_gamma[str(gamma)] = {"values": dict(zip(mrp.state_names, V.tolist())),
                                     "values_exact": dict(zip(mrp.state_names, V_exact.tolist())), "sweeps": sweeps}
            rows[f"γ={gamma}"] = V
            run.log({f"V/{n}": v for n, v in zip(mrp.state_names, V.tolist())}, step=int(round(gamma * 100)))
        run.print(f"\nV(s) of {mrp.name} by iterative policy evaluation (θ = {cfg.theta}):")
        run.print(values_table(mrp, rows, "γ"))
        last = per_gamma[str(gammas[-1])]
        return run.finish(returns=returns, per_gamma=per_gamma, values=last["values"])


if __name__ == "__main__":
    main(Config, train, description=__doc__)
