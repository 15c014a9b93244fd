"""LeanDQNLoss: TorchRL's DQNLoss computed on plain tensors, the same losses, gradients and priorities."""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.objectives import DQNLoss
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value import TD0Estimator

from envs import torchrl_private as private
from modules.tensor_form import QForm, tensor_form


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

    Fast path (``use_fast_path``, the run's --fast-path decision; undecided, the first forward decides as auto):
    where the value network declares its Q form (modules/tensor_form.QForm) and the estimator is TD(0); otherwise
    forward is DQNLoss's own.
    """

    def __init__(self, value_network, **kwargs):
        super().__init__(value_network, **kwargs)
        self._fast = None  # the run's decision; None: undecided
        object.__setattr__(self, "_q", None)  # Q(·; θ): the network itself, on the fast path
        object.__setattr__(self, "_q_target", None)  # Q(·; θ⁻): made at the first fast forward (_link)

    def fast_path_why_not(self) -> str | None:
        """Why forward cannot run on tensors (None: it can)."""
        if not isinstance(tensor_form(self.value_network), QForm):
            return "the Q-network declares no tensor form (modules/tensor_form.QForm)"
        if self.action_space not in ("one_hot", "categorical"):
            return f"the tensor path computes one-hot or categorical actions, not {self.action_space}"
        if not isinstance(self.value_estimator, TD0Estimator):
            return f"the tensor path computes the TD(0) target, not {type(self.value_estimator).__name__}'s"
        if getattr(self.value_estimator, "average_rewards", False):
            return "the tensor path does not standardise rewards (average_rewards)"
        return None

    def use_fast_path(self, on: bool) -> None:
        self._fast = on
        object.__setattr__(self, "_q", tensor_form(self.value_network).net if on else None)
        object.__setattr__(self, "_q_target", None)

    def _prefix(self) -> str:
        """Where the network's tensors sit in the loss's θ and θ⁻: its name inside the value network, plus '.'."""
        return next(name for name, m in self.value_network.named_modules() if m is self._q) + "."

    def _link(self) -> None:
        """Points the network's parameters and buffers at θ's (a pickled or deep-copied loss holds them apart, and
        the buffers are copies sharing storage, which a move of the loss moves apart) and makes Q(·; θ⁻): a copy
        of the network whose tensors are the loss's θ⁻ (shared storage, not copied), kept out of the module tree
        (object.__setattr__), so parameters() and state_dict() stay DQNLoss's own and HardUpdate / SoftUpdate /
        load_state_dict, all in place, reach it."""
        object.__setattr__(self, "_q", tensor_form(self.value_network).net)  # (a copied loss: the copy's network)
        prefix = self._prefix()
        theta = self.value_network_params.flatten_keys(".")
        for name, param in list(self._q.named_parameters()):  # the same objects, unless a copy split them
            if param is not theta[prefix + name]:
                owner, _, leaf = name.rpartition(".")
                self._q.get_submodule(owner)._parameters[leaf] = theta[prefix + name]
        for name, buffer in self._q.named_buffers():
            buffer.data = theta[prefix + name].data
        target = self._q
        if self.delay_value:
            target = copy.deepcopy(self._q).requires_grad_(False)
            theta_minus = self.target_value_network_params.flatten_keys(".")
            for name, tensor in list(target.named_parameters()) + list(target.named_buffers()):
                tensor.data = theta_minus[prefix + name].data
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
        key = tensor_form(self.value_network).in_key
        return net(td.get(("next", key) if next_ else key))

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
        if self._fast is None:  # (a loss used outside a run: decided once, as --fast-path auto would)
            self.use_fast_path(self.fast_path_why_not() is None)
        if not self._fast:
            return super().forward(tensordict)
        est, keys = self.value_estimator, self.tensor_keys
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
        return TensorDict(loss=private.reduce_loss(self, loss, tensordict=tensordict, weights=weights))
