"""A policy's action (deterministic or sampled), π_θ(·|s) and V(s) on plain tensors, for evaluation and collection
(recipes/common/collector_source) and PPO's loss (modules/pg_losses.LeanClipPPOLoss).

    act = deterministic_act(actor)      # None: not a policy this knows; use actor(td)
    action = act(observation)           # what actor(td)["action"] is under ExplorationType.DETERMINISTIC
    pi = policy_distribution(actor)     # pi(observation): what actor.get_dist(td) builds
    sample = sampling_act(actor)        # sample(observation): what actor(td) writes under ExplorationType.RANDOM
    v = value_network(critic)           # v(observation): what critic(td)["state_value"] holds

Calling a policy through TensorDict modules costs about twice the network itself on a CartPole batch (their
wrappers' bookkeeping per call), and most of an evaluation or a collection step is policy calls. Acting
deterministically draws no random numbers, so the action is a function of the network's output: the same network
and the same TorchRL function that picks the action, without the TensorDicts. A sampled action is drawn by the
function SafeProbabilisticModule draws it with, from the same global RNG, so the draws are the same too. It knows
the recipes' two shapes of policy, by exact type, and nothing else:

    ProbabilisticActor [TensorDictModule(net: observation → distribution parameters), SafeProbabilisticModule]
        a = the distribution's ``deterministic_sample`` (the most likely action; a Gaussian's mean),
        or a ~ π_θ(·|s) with log π_θ(a|s) (TorchRL's sample_and_log_prob)
    QValueActor [TensorDictModule(Q-net: observation → Q(s, ·)), QValueModule without an action mask]
        a = QValueModule's own argmax
    ValueOperator(V-net: observation → state_value)

tests/unit/test_tensor_act.py checks the actions against the TensorDict call; tests/unit/test_pg_parts.py the
loss.
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, QValueActor, QValueModule, SafeProbabilisticModule, ValueOperator
from torchrl.modules.distributions.utils import sample_and_log_prob


def _plain(*modules) -> bool:
    """No hooks that could change inputs or outputs (e.g. SafeProbabilisticModule's projection onto the spec)."""
    return all(not (m._forward_hooks or m._forward_pre_hooks) for m in modules)


def _net(module, out: int):
    """The network of a TensorDictModule that calls it on the observation alone into ``out`` keys, or None."""
    plain_call = module.method is None and not module.method_kwargs and module._kwargs is None
    if list(module.in_keys) == ["observation"] and len(module.out_keys) == out and plain_call:
        return module.module
    return None


def _actor_parts(policy):
    """(first, second) modules of ``policy`` when it is one of the shapes above, unhooked, else None."""
    modules = getattr(policy, "module", None)
    if not isinstance(modules, nn.ModuleList) or len(modules) != 2 or not _plain(policy, *modules):
        return None
    if type(modules[0]) is not TensorDictModule:
        return None
    return modules[0], modules[1]


def _distribution_parts(policy):
    """(first, second, net, build) of a ProbabilisticActor of the shape above: ``net(obs)`` gives the distribution
    parameters (a tuple) and ``build(params)`` π_θ(·|s) as ``policy.get_dist(td)`` builds it; None otherwise."""
    parts = _actor_parts(policy)
    if parts is None or type(policy) is not ProbabilisticActor or type(parts[1]) is not SafeProbabilisticModule:
        return None
    first, second = parts
    module = _net(first, len(second.in_keys))
    if (module is None or second.num_samples is not None or list(first.out_keys) != list(second.in_keys)
            or policy.return_composite):
        return None
    names = [k[-1] if isinstance(k, tuple) else k for k in second.dist_keys]
    make, kwargs = second.distribution_class, dict(second.distribution_kwargs)

    def net(obs):
        params = module(obs)
        return params if isinstance(params, tuple) else (params,)

    def build(params):
        return make(**dict(zip(names, params)), **kwargs)
    return first, second, net, build


def policy_distribution(policy):
    """observation → π_θ(·|s), the distribution ``policy.get_dist(td)`` builds, for a ProbabilisticActor of the
    shape above (None otherwise). Used by deterministic_act and by modules/pg_losses.LeanClipPPOLoss."""
    found = _distribution_parts(policy)
    if found is None:
        return None
    _, _, net, build = found
    return lambda obs: build(net(obs))


def sampling_act(policy):
    """observation → {distribution parameters, action, log π_θ(a|s)}: what ``policy`` writes into a TensorDict
    under ExplorationType.RANDOM (a ~ π_θ(·|s) drawn from the global RNG by TorchRL's own sample_and_log_prob,
    as SafeProbabilisticModule draws it), for a ProbabilisticActor of the shape above that returns log π and has
    no generator of its own; None otherwise. Used by recipes/common/collector_source.CollectorSource."""
    found = _distribution_parts(policy)
    if found is None:
        return None
    first, second, net, build = found
    if (not second.return_log_prob or getattr(second, "_generator", None) is not None
            or getattr(second, "_generator_key", None) is not None or list(second.dist_sample_keys) != ["action"]
            or not all(isinstance(k, str) for k in (*first.out_keys, second.log_prob_key))):
        return None  # (nested keys: a flat dict of tensors would not nest them as the TensorDict call does)
    param_keys, log_prob_key = list(first.out_keys), second.log_prob_key

    def act(obs):
        params = net(obs)
        dist = build(params)
        action, log_prob = sample_and_log_prob(dist, reparameterize=dist.has_rsample)
        return {**dict(zip(param_keys, params)), "action": action, log_prob_key: log_prob}
    return act


def value_network(critic, value_key: str = "state_value"):
    """observation → V(s): the network of a plain ValueOperator writing ``value_key`` (None otherwise)."""
    if type(critic) is not ValueOperator or not _plain(critic) or list(critic.out_keys) != [value_key]:
        return None
    return _net(critic, 1)


def deterministic_act(policy):
    """observation → ``policy``'s deterministic action, or None where ``policy`` is not one of the shapes above."""
    parts = _actor_parts(policy)
    if parts is None:
        return None
    first, second = parts
    if type(policy) is ProbabilisticActor:
        distribution = policy_distribution(policy)
        if distribution is None or not hasattr(second.distribution_class, "deterministic_sample"):
            return None  # (without deterministic_sample TorchRL falls back to the mean or mode)
        return lambda obs: distribution(obs).deterministic_sample
    if (type(policy) is QValueActor and type(second) is QValueModule and second.action_mask_key is None
            and second.strict_shape is True):  # (other settings may reshape the action)
        net = _net(first, 1)
        if net is None or list(first.out_keys) != [second.action_value_key]:
            return None
        pick = second.action_func_mapping[second.action_space]
        return lambda obs: pick(net(obs))
    return None
