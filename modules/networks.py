"""Q-networks of Part II, built from TorchRL's MLP and ConvNet where they exist.

    q = mlp_q_net(obs_dim=4, num_actions=2)                   # book ch 7: MLP 64-64, ReLU
    q = DuelingMLP(obs_dim=4, num_actions=2)                  # book ch 8: Q = V + A − mean_a A
    q = nature_cnn(num_actions=6)                             # Nature DQN on 4×84×84 uint8 frames
    q = dueling_cnn(num_actions=6)                            # TorchRL's DuelingCnnDQNet on the same input
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP, ConvNet, DuelingCnnDQNet


def mlp_q_net(obs_dim: int, num_actions: int, hidden: tuple[int, ...] = (64, 64)) -> nn.Module:
    """Q(s, ·; θ): one output per action."""
    return MLP(in_features=obs_dim, out_features=num_actions, num_cells=list(hidden), activation_class=nn.ReLU)


class DuelingMLP(nn.Module):
    """Dueling head on an MLP torso: Q(s,a) = V(s) + A(s,a) − mean_a' A(s,a') (the mean makes V and A identifiable)."""

    def __init__(self, obs_dim: int, num_actions: int, hidden: tuple[int, ...] = (64, 64)):
        super().__init__()
        *torso, last = hidden
        self.torso = MLP(in_features=obs_dim, out_features=last, num_cells=list(torso), activation_class=nn.ReLU,
                         activate_last_layer=True)
        self.value = nn.Linear(last, 1)  # V(s)
        self.advantage = nn.Linear(last, num_actions)  # A(s, a)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.torso(obs)
        return dueling_aggregate(self.value(h), self.advantage(h))


def dueling_aggregate(value: torch.Tensor, advantage: torch.Tensor) -> torch.Tensor:
    """Q = V + A − mean_a A, with V [..., 1] and A [..., num_actions]."""
    return value + advantage - advantage.mean(-1, keepdim=True)


class Scale255(nn.Module):
    """uint8 frames → float in [0, 1] (the book divides by 255 inside the network)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.float().div(255.0)


NATURE_CNN = dict(num_cells=[32, 64, 64], kernel_sizes=[8, 4, 3], strides=[4, 2, 1], activation_class=nn.ReLU)


def kaiming_uniform(module: nn.Module) -> nn.Module:
    """The book initialises its Atari networks Kaiming-uniform with zero biases."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.kaiming_uniform_(m.weight, nonlinearity="relu")
            nn.init.zeros_(m.bias)
    return module


def nature_cnn(num_actions: int, in_channels: int = 4) -> nn.Module:
    """Nature DQN: conv 32·8/4, 64·4/2, 64·3/1, FC 512, one output per action; input uint8 [.., 4, 84, 84]."""
    net = nn.Sequential(
        Scale255(),
        ConvNet(in_features=in_channels, **NATURE_CNN),  # flattens to 64·7·7 = 3136
        nn.Linear(3136, 512), nn.ReLU(),
        nn.Linear(512, num_actions),
    )
    return kaiming_uniform(net)


def dueling_cnn(num_actions: int, in_channels: int = 4) -> nn.Module:
    """TorchRL's DuelingCnnDQNet (Nature torso, V and A heads of 512) on uint8 frames."""
    net = DuelingCnnDQNet(out_features=num_actions, out_features_value=1,
                          cnn_kwargs=dict(in_features=in_channels, **NATURE_CNN),
                          mlp_kwargs=dict(num_cells=[512], activation_class=nn.ReLU))
    net = nn.Sequential(Scale255(), net)
    net(torch.zeros(1, in_channels, 84, 84, dtype=torch.uint8))  # materialise its lazy layers
    return kaiming_uniform(net)
