"""Chapter 8.3: dueling DQN (with the Double DQN target): Q(s, a) = V(s) + A(s, a) − mean_a' A(s, a').

    python -m recipes.dueling_dqn                                  # CartPole-v1, CPU settings
    python -m recipes.dueling_dqn --env ALE/Riverraid-v5 --preset book

The only change from recipes/double_dqn.py is the network: modules/networks.py DuelingMLP (TorchRL has no MLP
dueling net) or TorchRL's DuelingCnnDQNet on Atari frames.
"""

from __future__ import annotations

from dataclasses import dataclass

from envs.gym_envs import is_atari, obs_dim
from modules.networks import DuelingMLP, dueling_cnn
from recipes import double_dqn, dqn
from recipes.common.config import main


@dataclass
class Config(double_dqn.Config):
    pass


def make_network(cfg: dqn.Config, env, num_actions: int):
    return dueling_cnn(num_actions) if is_atari(cfg.env) else DuelingMLP(obs_dim(env), num_actions, cfg.hidden)


def train(cfg: Config, **components) -> dict:
    return dqn.train(cfg, recipe="dueling_dqn", make_network=make_network, make_loss=double_dqn.make_loss,
                     **components)


if __name__ == "__main__":
    main(Config, train, description=__doc__)
