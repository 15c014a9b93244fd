"""Chapter 8.1: Double DQN: a' is chosen by the online network θ and evaluated by the target network θ⁻.

    python -m recipes.double_dqn                                   # CartPole-v1, CPU settings
    python -m recipes.double_dqn --env ALE/Riverraid-v5 --preset book

y = r + γ (1 − terminated) Q(s', argmax_a' Q(s', a'; θ); θ⁻). The only change from recipes/dqn.py is the loss.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from torchrl.objectives import DQNLoss

from recipes import dqn
from recipes.common.config import main

# Chapter 8's Atari runs: the chapter 7 setup with ε_end 0.01 and θ⁻ synced every 5000 updates.
CH8_ATARI = {**dqn.BOOK_ATARI, "epsilon_end": 0.01, "target_update_every": 5_000}


@dataclass
class Config(dqn.Config):
    PRESETS: ClassVar = {"book": {"classic control": dqn.BOOK_CLASSIC, "Atari": CH8_ATARI}}


def make_loss(cfg: dqn.Config, actor) -> DQNLoss:
    return dqn.make_loss(cfg, actor, double_dqn=True)  # the one change: a' by θ, evaluated by θ⁻


def train(cfg: Config, **components) -> dict:
    return dqn.train(cfg, recipe="double_dqn", make_loss=make_loss, **components)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
