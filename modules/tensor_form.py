"""The fast path's contract: a policy or value function on plain tensors, declared by whoever builds it.

    actor.tensor_form = PolicyForm(net, OneHotCategorical, ["logits"])   # π_θ(·|s) from net(observation)
    critic.tensor_form = ValueForm(net)                                 # V_w(s) = net(observation)
    actor.tensor_form = QForm(net, pick)                                # Q(s, ·; θ) = net(observation)
    form.act(obs)       # the evaluation's action        form.sample(obs)   # the behaviour policy's outputs
    form = tensor_form(policy)                                          # None: no contract, TorchRL's path

The recipes' networks are plain ``nn.Module``s from an observation tensor to the distribution's parameters, V(s)
or Q(s, ·). modules/policies.py wraps each in the TorchRL module the recipes use (``ProbabilisticActor``,
``ValueOperator``, ``QValueActor``) and attaches its form: the promise that the form computes, from the
observation alone, what the TorchRL module writes into a TensorDict. The fast path (evaluation and collection in
recipes/common/collector_source.py, the losses of modules/pg_losses.py and modules/dqn_loss.py) calls the form;
it never looks at the TorchRL module's type, keys or hooks. A module without a form, e.g. one a user built, takes
TorchRL's own path. A hook added to a module that carries a form is not seen by the form: such a run passes
``--fast-path off`` (docs: "Which parts run fast").

Every form acts as TorchRL would: the distribution is TorchRL's class with the actor's keyword arguments, a
sample is drawn by TorchRL's ``sample_and_log_prob`` from the global RNG (as SafeProbabilisticModule draws it),
the greedy action is QValueModule's own function. tests/unit/test_tensor_form.py checks each against the
TensorDict call.
"""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.modules.distributions.utils import sample_and_log_prob


class PolicyForm:
    """π_θ(·|s) on tensors: ``net(obs)`` gives the distribution's parameters (a tensor or a tuple, in the order of
    ``param_keys``), and ``distribution_class(**params, **kwargs)`` builds π_θ(·|s)."""

    def __init__(self, net: nn.Module, distribution_class, param_keys, distribution_kwargs: dict | None = None, *,
                 in_key: str = "observation", log_prob_key: str = "action_log_prob"):
        self.net, self.distribution_class = net, distribution_class
        self.param_keys, self.kwargs = tuple(param_keys), dict(distribution_kwargs or {})
        self.in_key, self.log_prob_key = in_key, log_prob_key

    def params(self, obs: torch.Tensor) -> tuple:
        out = self.net(obs)
        return out if isinstance(out, tuple) else (out,)

    def build(self, params: tuple):
        """π_θ(·|s) from its parameters, as the actor's ``get_dist`` builds it."""
        return self.distribution_class(**dict(zip(self.param_keys, params)), **self.kwargs)

    def distribution(self, obs: torch.Tensor):
        return self.build(self.params(obs))

    def sample(self, obs: torch.Tensor) -> dict:
        """a ~ π_θ(·|s) with log π_θ(a|s) and the parameters: what the actor writes under ExplorationType.RANDOM."""
        params = self.params(obs)
        dist = self.build(params)
        action, log_prob = sample_and_log_prob(dist, reparameterize=dist.has_rsample)
        return {**dict(zip(self.param_keys, params)), "action": action, self.log_prob_key: log_prob}

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The evaluation's action: the distribution's ``deterministic_sample`` (the most likely action; μ), what
        the actor writes under ExplorationType.DETERMINISTIC."""
        return self.distribution(obs).deterministic_sample


class ValueForm:
    """V_w(s) on tensors: ``net(obs)``."""

    def __init__(self, net: nn.Module, *, in_key: str = "observation", value_key: str = "state_value"):
        self.net, self.in_key, self.value_key = net, in_key, value_key

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class QForm:
    """Q(s, ·; θ) on tensors: ``net(obs)``; the greedy action is ``pick(Q)``, QValueModule's own action function
    for the actor's action space (a one-hot of the maximum, ties all marked, or its index)."""

    def __init__(self, net: nn.Module, pick: Callable, action_space: str, *, in_key: str = "observation"):
        self.net, self.pick, self.action_space, self.in_key = net, pick, action_space, in_key

    def q(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy action, what the QValueActor writes."""
        return self.pick(self.net(obs))


class CallForm:
    """A TorchRL policy that its builder declares reads the observation alone (e.g. DQN's ε-greedy behaviour
    policy): ``sample(obs)`` calls it on a TensorDict of the observation and returns the entries it writes."""

    def __init__(self, policy, out_keys, *, in_key: str = "observation"):
        self.policy, self.out_keys, self.in_key = policy, tuple(out_keys), in_key

    def sample(self, obs: torch.Tensor) -> dict:
        out = self.policy(TensorDict({self.in_key: obs}, batch_size=obs.shape[:1]))
        return {k: out.get(k) for k in self.out_keys}


class ActForm:
    """An evaluation policy on tensors: ``act(obs)`` gives its action (e.g. a ~ π_θ(·|s) for --eval-sample)."""

    def __init__(self, act: Callable[[torch.Tensor], torch.Tensor]):
        self.act = act


def tensor_form(component):
    """The form ``component`` declares (its ``tensor_form`` attribute), or None."""
    return getattr(component, "tensor_form", None)


def attach(component, form):
    """``component`` with ``form`` declared (works on TorchRL modules and on plain functions)."""
    object.__setattr__(component, "tensor_form", form) if isinstance(component, nn.Module) else setattr(
        component, "tensor_form", form)
    return component
