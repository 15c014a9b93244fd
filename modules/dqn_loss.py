"""LeanDQNLoss: TorchRL's DQNLoss computed on plain tensors, the same losses, gradients and priorities."""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.modules import QValueModule
from torchrl.objectives import DQNLoss
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value import TD0Estimator


class LeanDQNLoss(DQNLoss):
    """DQNLoss (the same constructor, parameters θ and θ⁻, keys, TD(0) estimator and target updaters) whose
    forward calls the Q-network on tensors:

        δ = y − Q(s, a; θ),  y = r + γ (1 − terminated) Q(s', a*; θ⁻)
        a* = argmax_a' Q(s', a'; θ⁻)   (DQN)   or   argmax_a' Q(s', a'; θ)   (double_dqn=True)
        loss = mean L(δ) (L = δ², or Huber with loss_function="smooth_l1"), priority = δ² (written to the batch)

    What it leaves out, per update: the batch clone, three swaps of θ / θ⁻ into the QValueActor (``to_module``),
    the QValueActor's TensorDict passes, and the value estimator's ``step_mdp``. θ⁻ lives in a copy of the network
    whose parameters share storage with the loss's ``target_value_network_params``, so HardUpdate / SoftUpdate
    and ``load_state_dict`` (all in place) reach it. The operations are DQNLoss's own, in its order (the one-hot
    argmax as ``QValueModule`` takes it), so both give bit-equal results (tests/unit/test_dqn_loss.py).
    Takes a QValueActor (a TensorDictModule of the network, then a QValueModule without an action mask) and
    TD(0), the estimator DQN uses; anything else is refused with a message that names DQNLoss.
    """

    def __init__(self, value_network, **kwargs):
        super().__init__(value_network, **kwargs)
        inner = getattr(self.value_network, "module", None)  # (DQNLoss wraps a bare network in a QValueActor)
        parts = list(inner) if isinstance(inner, torch.nn.ModuleList) else []
        if (len(parts) != 2 or not isinstance(parts[0], TensorDictModule) or not isinstance(parts[1], QValueModule)
                or parts[1].action_mask_key is not None or self.action_space not in ("one_hot", "categorical")
                or parts[1].action_space != self.action_space):
            raise ValueError("LeanDQNLoss takes a QValueActor over one network (no action mask, one-hot or "
                             "categorical actions); use torchrl's DQNLoss for other value networks")
        object.__setattr__(self, "_q", parts[0].module)  # Q(·; θ): the network itself
        self._q_in_keys = list(parts[0].in_keys)
        object.__setattr__(self, "_q_target", None)  # Q(·; θ⁻): made at the first forward (_link)

    # Where the network's tensors sit in the loss's θ and θ⁻ (QValueActor → its TensorDictModule → the network).
    PREFIX = "module.0.module."

    def _link(self) -> None:
        """Points the network's parameters and buffers at θ's (a pickled or deep-copied loss holds them apart, and
        the buffers are copies sharing storage, which a move of the loss moves apart) and makes Q(·; θ⁻): a copy
        of the network whose tensors are the loss's θ⁻ (shared storage, not copied), kept out of the module tree
        (object.__setattr__), so parameters() and state_dict() stay DQNLoss's own and HardUpdate / SoftUpdate /
        load_state_dict, all in place, reach it."""
        theta = self.value_network_params.flatten_keys(".")
        for name, param in list(self._q.named_parameters()):  # the same objects, unless a copy split them
            if param is not theta[self.PREFIX + name]:
                owner, _, leaf = name.rpartition(".")
                self._q.get_submodule(owner)._parameters[leaf] = theta[self.PREFIX + name]
        for name, buffer in self._q.named_buffers():
            buffer.data = theta[self.PREFIX + name].data
        target = self._q
        if self.delay_value:
            target = copy.deepcopy(self._q).requires_grad_(False)
            theta_minus = self.target_value_network_params.flatten_keys(".")
            for name, tensor in list(target.named_parameters()) + list(target.named_buffers()):
                tensor.data = theta_minus[self.PREFIX + name].data
        object.__setattr__(self, "_q_target", target)

    def _apply(self, *args, **kwargs):  # .to(device) / .double() give θ⁻ new tensors: link again at next forward
        out = super()._apply(*args, **kwargs)
        object.__setattr__(self, "_q_target", None)
        return out

    def __getstate__(self):  # pickling would split the shared storage: the copy is made again after loading
        state = dict(super().__getstate__())  # (a copy: the default is the live __dict__)
        state["_q_target"] = None
        return state

    def _q_values(self, net, td: TensorDictBase, next_: bool) -> torch.Tensor:
        return net(*(td.get(("next", k) if next_ else k) for k in self._q_in_keys))

    def _greedy(self, q: torch.Tensor) -> torch.Tensor:
        """a* as QValueModule takes it: a one-hot of the maximum (ties all marked), or its index."""
        if self.action_space == "one_hot":
            return (q == q.max(dim=-1, keepdim=True)[0]).to(torch.long)
        return torch.argmax(q, dim=-1).to(torch.long)

    def _value_of(self, q: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q(s, a) for a one-hot or index action, keeping the last dim."""
        if self.action_space == "one_hot":
            return (action * q).sum(-1, True)
        return q.gather(-1, action.unsqueeze(-1))

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        if not isinstance(self.value_estimator, TD0Estimator):
            raise ValueError("LeanDQNLoss computes the TD(0) target; use torchrl's DQNLoss for "
                             f"{type(self.value_estimator).__name__}")
        if getattr(est := self.value_estimator, "average_rewards", False):
            raise ValueError("LeanDQNLoss does not standardise rewards (average_rewards); use torchrl's DQNLoss")
        keys = self.tensor_keys
        if self._q_target is None:
            self._link()
        if self._q_target.training != self._q.training:  # train()/eval() reach the network, not the copy
            self._q_target.train(self._q.training)
        action = tensordict.get(keys.action)
        q = self._q_values(self._q, tensordict, next_=False)  # Q(s, ·; θ), with gradients
        if self.action_space == "categorical":
            pred = torch.gather(q, -1, index=action if action.ndim == q.ndim else action.unsqueeze(-1)).squeeze(-1)
        else:
            pred = (q * action.to(torch.float)).sum(-1)
        with torch.no_grad():  # y = r + γ (1 − terminated) Q(s', a*; θ⁻); s' through θ first, as DQNLoss does
            a_star = self._greedy(self._q_values(self._q, tensordict, next_=True)) if self.double_dqn else None
            q_next = self._q_values(self._q_target, tensordict, next_=True)
            if a_star is None:
                a_star = self._greedy(q_next)
            next_value = self._value_of(q_next, a_star)
            reward = tensordict.get(("next", keys.reward))
            done = tensordict.get(("next", keys.done))
            terminated = tensordict.get(("next", keys.terminated), default=done)
            gamma = est.gamma.to(reward.device)
            steps = tensordict.get(est.tensor_keys.steps_to_next_obs, None)
            if steps is not None:
                gamma = gamma ** steps.view_as(reward)
            if not next_value.shape == reward.shape == terminated.shape:  # as td0_return_estimate refuses them
                raise RuntimeError(f"LeanDQNLoss: Q(s', a*) {tuple(next_value.shape)}, reward "
                                   f"{tuple(reward.shape)} and terminated {tuple(terminated.shape)} must have "
                                   "one shape ([B, 1])")
            target = (reward + gamma * (~terminated).int() * next_value).squeeze(-1)
            priority = (pred - target).pow(2).unsqueeze(-1)
        tensordict.set(keys.priority, priority.to(tensordict.device) if tensordict.device is not None
                       else priority, inplace=True)
        loss = distance_loss(pred, target, self.loss_function)
        weights = None
        if self.use_prioritized_weights in (True, "auto") and keys.priority_weight in tensordict.keys():
            weights = tensordict.get(keys.priority_weight)
        return TensorDict(loss=self._reduce_loss(loss, tensordict=tensordict, weights=weights))
