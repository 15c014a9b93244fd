"""The one place where the recipes' plain networks become TorchRL modules, each with its tensor form
(modules/tensor_form.py, the fast path's contract): π_θ(a|s) and V(s) of Part III, Q(s, ·) of Part II.

    actor = q_value_actor(q_net, env.action_spec)                             # a = argmax_a Q(s, a; θ) (ch 7-8)
    policy = epsilon_greedy(actor, EGreedyModule(env.action_spec, ...))       # the ε-greedy behaviour policy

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
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import (MLP, ActorValueOperator, ConvNet, OneHotCategorical, ProbabilisticActor, QValueActor,
                             QValueModule, ValueOperator)
from torchrl.modules.distributions import IndependentNormal

from modules.networks import NATURE_CNN, Scale255, kaiming_uniform as _kaiming_uniform
from modules.tensor_form import ActForm, CallForm, PolicyForm, QForm, ValueForm, attach, tensor_form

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


def policy_head(env, in_features: int) -> tuple[nn.Module, list[str], type]:
    """π's output layer: logits of a categorical, or (μ, σ) of a Gaussian; with its out keys and distribution."""
    if _is_discrete(env):
        linear = orthogonal(nn.Linear(in_features, _action_dim(env)), 0.01)  # near-uniform π at the start
        return linear, ["logits"], OneHotCategorical
    return GaussianHead(in_features, _action_dim(env)), ["loc", "scale"], IndependentNormal


def probabilistic_actor(env, net: nn.Module, in_key: str, out_keys: list[str],
                        distribution_class) -> ProbabilisticActor:
    """π_θ as TorchRL's ProbabilisticActor over ``net`` (``in_key`` → distribution parameters), writing ``action``
    and its log π; its tensor form (modules/tensor_form.PolicyForm) calls ``net`` itself."""
    module = TensorDictModule(net, in_keys=[in_key], out_keys=out_keys)
    actor = ProbabilisticActor(module, in_keys=out_keys, distribution_class=distribution_class, spec=env.action_spec,
                               return_log_prob=True)
    return attach(actor, PolicyForm(net, distribution_class, out_keys, in_key=in_key,
                                    log_prob_key=actor.log_prob_keys[0]))


def value_operator(net: nn.Module, in_key: str, *, form_net: nn.Module | None = None) -> ValueOperator:
    """V_w as TorchRL's ValueOperator over ``net``, writing ``state_value``; its tensor form calls ``form_net``
    (default ``net``: the same function from the observation)."""
    return attach(ValueOperator(net, in_keys=[in_key]), ValueForm(form_net or net, in_key=in_key))


def orthogonal_mlp(in_features: int, hidden: tuple[int, ...], activation: str,
                   out_features: int | None = None) -> nn.Module:
    """An MLP with orthogonal weights (gain √2 on hidden layers, 1 on an output layer) and zero biases: the
    initialisation of the PPO implementations that score highest on MuJoCo (docs: policy gradients)."""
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
        orthogonal(layer, 1.0 if output else math.sqrt(2))
    return net


def orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer


def atari_torso() -> nn.Module:
    """Nature CNN torso: uint8 4×84×84 → 512 features (conv 32·8/4, 64·4/2, 64·3/1, FC 512)."""
    return _kaiming_uniform(nn.Sequential(Scale255(), ConvNet(in_features=4, **NATURE_CNN), nn.Linear(3136, 512),
                                          nn.ReLU()))


def make_actor_critic(env, *, hidden: tuple[int, ...] = (64, 64), activation: str = "tanh", shared: bool = False,
                      critic: bool = True) -> tuple[ProbabilisticActor, TensorDictModule | None]:
    """(π_θ, V_w) for ``env``, each with its tensor form. Atari frames (``pixels``) always share a Nature CNN
    torso; MLPs share one if ``shared``. ``critic=False`` (plain REINFORCE) gives no V."""
    if "pixels" in env.observation_spec.keys():
        shared, in_key, width, torso = True, "pixels", 512, atari_torso()
    else:
        in_key = "observation"
        obs_dim = int(env.observation_spec["observation"].shape[-1])
        width, torso = hidden[-1], (orthogonal_mlp(obs_dim, hidden, activation) if shared else None)
    if shared:  # TorchRL runs the torso once per module call; the forms run torso then head, the same function
        common = TensorDictModule(torso, in_keys=[in_key], out_keys=["hidden"])
        value_head = orthogonal(nn.Linear(width, 1), 1.0)  # (before π's head: the initialisation order is the seed's)
        value = ValueOperator(value_head, in_keys=["hidden"])
        layer, out_keys, dist = policy_head(env, width)
        head = ProbabilisticActor(TensorDictModule(layer, in_keys=["hidden"], out_keys=out_keys), in_keys=out_keys,
                                  distribution_class=dist, spec=env.action_spec, return_log_prob=True)
        both = ActorValueOperator(common, head, value)
        actor = attach(both.get_policy_operator(), PolicyForm(nn.Sequential(torso, layer), dist, out_keys,
                                                              in_key=in_key, log_prob_key=head.log_prob_keys[0]))
        critic_op = attach(both.get_value_operator(), ValueForm(nn.Sequential(torso, value_head), in_key=in_key))
        return actor, critic_op if critic else None
    torso = orthogonal_mlp(obs_dim, hidden, activation)  # (before π's head: the initialisation order is the seed's)
    layer, out_keys, dist = policy_head(env, width)
    actor = probabilistic_actor(env, nn.Sequential(torso, layer), in_key, out_keys, dist)
    value = value_operator(orthogonal_mlp(obs_dim, hidden, activation, out_features=1), in_key) if critic else None
    return actor, value


def q_value_actor(net: nn.Module, spec, in_key: str = "observation") -> QValueActor:
    """a = argmax_a Q(s, a; θ) as TorchRL's QValueActor over ``net`` (``in_key`` → Q(s, ·)) for the action spec
    ``spec``; its tensor form calls ``net`` and picks the action with QValueModule's own function for it."""
    actor = QValueActor(net, in_keys=[in_key], spec=spec)
    greedy = QValueModule(spec=spec)  # (the same action space and function as the actor's own)
    return attach(actor, QForm(net, greedy.action_func_mapping[greedy.action_space], greedy.action_space,
                               in_key=in_key))


def epsilon_greedy(actor: QValueActor, explore) -> TensorDictSequential:
    """The behaviour policy: ``explore`` (an EGreedyModule) after the greedy ``actor``. Both read the observation
    alone, which its tensor form (a CallForm: TorchRL's own call on the observation) declares."""
    policy = TensorDictSequential(actor, explore)
    in_key = actor.in_keys[0]
    return attach(policy, CallForm(policy, ["action", "action_value", "chosen_action_value"], in_key=in_key))


def sampling_policy(actor):
    """``actor`` acting by a ~ π_θ(·|s) inside any evaluation (which runs deterministically), with the tensor
    form of that draw when ``actor`` has one."""
    def policy(td):
        with set_exploration_type(ExplorationType.RANDOM):
            return actor(td)

    form = tensor_form(actor)
    return attach(policy, ActForm(lambda obs: form.sample(obs)["action"])) if isinstance(form, PolicyForm) else policy


def epsilon_greedy_eval(actor, explore):
    """``actor`` acting ε-greedily by ``explore`` inside any evaluation (EGreedyModule acts only under
    ExplorationType.RANDOM; evaluations run deterministically). Reads the observation alone, as its form says."""
    def policy(td):
        with set_exploration_type(ExplorationType.RANDOM):
            return explore(actor(td))

    call = CallForm(policy, ["action"], in_key=actor.in_keys[0])
    return attach(policy, ActForm(lambda obs: call.sample(obs)["action"]))
