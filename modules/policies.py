"""Policies π_θ(a|s) and state values V(s) of Part III, as TorchRL modules built from the env's specs.

    actor, critic = make_actor_critic(env, hidden=(64, 64))                   # separate networks (book ch 9-10)
    actor, critic = make_actor_critic(env, hidden=(64, 64, 64), shared=True)  # one torso, π and V heads (ch 11)
    actor, critic = make_actor_critic(atari_env)                              # shared Nature CNN on 4×84×84 frames

Discrete actions get a categorical π over logits; continuous actions a Gaussian N(μ(s), σ²) with a learned,
state-independent log σ, starting at −0.5 (the action is clipped to the env's bounds on its way into the env, see
envs/gym_envs.py).
The actor writes ``action`` and ``action_log_prob`` (log π(a|s) of the sampled action); the critic writes
``state_value``.
"""

from __future__ import annotations

import math

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ActorValueOperator, ConvNet, OneHotCategorical, ProbabilisticActor, ValueOperator
from torchrl.modules.distributions import IndependentNormal

from modules.networks import NATURE_CNN, Scale255, kaiming_uniform as _kaiming_uniform

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


class GaussianHead(nn.Module):
    """h → (μ, σ): μ = W h + b, σ = exp(log σ) with log σ a learned vector (one per action dimension)."""

    def __init__(self, in_features: int, action_dim: int, log_std_init: float = -0.5):
        super().__init__()
        self.mu = nn.Linear(in_features, action_dim)
        self.log_std = nn.Parameter(torch.full((action_dim,), log_std_init))
        nn.init.orthogonal_(self.mu.weight, gain=0.01)  # start near μ = 0: a wide, centred first policy
        nn.init.zeros_(self.mu.bias)

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc = self.mu(h)
        return loc, self.log_std.exp().expand_as(loc)


def _is_discrete(env) -> bool:
    return env.action_spec.domain == "discrete"


def _action_dim(env) -> int:
    return int(env.action_spec.shape[-1])


def _head(env, in_features: int) -> tuple[nn.Module, list[str], type]:
    """π's output layer: logits of a categorical, or (μ, σ) of a Gaussian; with its out keys and distribution."""
    if _is_discrete(env):
        linear = _orthogonal(nn.Linear(in_features, _action_dim(env)), 0.01)  # near-uniform π at the start
        return linear, ["logits"], OneHotCategorical
    return GaussianHead(in_features, _action_dim(env)), ["loc", "scale"], IndependentNormal


def _actor(env, net: nn.Module, in_key: str, head) -> ProbabilisticActor:
    layer, out_keys, dist = head
    module = TensorDictModule(nn.Sequential(net, layer) if net is not None else layer, in_keys=[in_key],
                              out_keys=out_keys)
    return ProbabilisticActor(module, in_keys=out_keys, distribution_class=dist, spec=env.action_spec,
                              return_log_prob=True)


def _mlp(in_features: int, hidden: tuple[int, ...], activation: str, out_features: int | None = None) -> nn.Module:
    """An MLP with orthogonal weights (gain √2 on hidden layers, 1 on an output layer) and zero biases: the
    initialisation of the PPO implementations that score highest on MuJoCo (measured in the README)."""
    if out_features is None:  # a torso: hidden layers only, activated
        *cells, last = hidden
        net = MLP(in_features=in_features, out_features=last, num_cells=list(cells),
                  activation_class=ACTIVATIONS[activation], activate_last_layer=True)
    else:
        net = MLP(in_features=in_features, out_features=out_features, num_cells=list(hidden),
                  activation_class=ACTIVATIONS[activation])
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    for i, layer in enumerate(linears):
        output = out_features is not None and i == len(linears) - 1
        _orthogonal(layer, 1.0 if output else math.sqrt(2))
    return net


def _orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer


def atari_torso() -> nn.Module:
    """Nature CNN torso: uint8 4×84×84 → 512 features (conv 32·8/4, 64·4/2, 64·3/1, FC 512)."""
    return _kaiming_uniform(nn.Sequential(Scale255(), ConvNet(in_features=4, **NATURE_CNN), nn.Linear(3136, 512),
                                          nn.ReLU()))


def make_actor_critic(env, *, hidden: tuple[int, ...] = (64, 64), activation: str = "tanh", shared: bool = False,
                      critic: bool = True) -> tuple[ProbabilisticActor, TensorDictModule | None]:
    """(π_θ, V_w) for ``env``. Atari frames (``pixels``) always share a Nature CNN torso; MLPs share one if
    ``shared``. ``critic=False`` (plain REINFORCE) gives no V."""
    if "pixels" in env.observation_spec.keys():
        shared, in_key, width, torso = True, "pixels", 512, atari_torso()
    else:
        in_key = "observation"
        obs_dim = int(env.observation_spec["observation"].shape[-1])
        width, torso = hidden[-1], (_mlp(obs_dim, hidden, activation) if shared else None)
    if shared:
        common = TensorDictModule(torso, in_keys=[in_key], out_keys=["hidden"])
        value = ValueOperator(_orthogonal(nn.Linear(width, 1), 1.0), in_keys=["hidden"])
        both = ActorValueOperator(common, _actor(env, None, "hidden", _head(env, width)), value)
        return both.get_policy_operator(), both.get_value_operator() if critic else None
    actor = _actor(env, _mlp(obs_dim, hidden, activation), in_key, _head(env, width))
    value = ValueOperator(_mlp(obs_dim, hidden, activation, out_features=1), in_keys=[in_key]) if critic else None
    return actor, value
