"""What TorchRL lacks for the book's policy-gradient recipes: the γ^t weights of REINFORCE, a critic-free
policy-gradient loss, reward scaling by the running std of the return, and PPO's clipped loss with less work
per call.

    w = gamma_t(done, γ)                             # γ^t, t = step index inside its episode
    loss = PolicyGradientLoss(actor)(td)             # −mean(log π(a_t|s_t) · advantage_t) − c_H · H(π)
    reward = ReturnScaler(γ)(reward, done)           # r_t / std(running discounted return)
    loss = LeanClipPPOLoss(actor, critic, ...)       # TorchRL's ClipPPOLoss, the same losses and gradients

Monte Carlo returns G_t are modules/returns.py's ``discounted_returns``; whole-episode batches are
modules/episodes.py's ``EpisodeBatcher``. TorchRL's ReinforceLoss and A2CLoss both demand a critic, so plain
REINFORCE (book 9.3) uses PolicyGradientLoss.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.modules.distributions.utils import has_analytic_entropy
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.utils import distance_loss

from envs import torchrl_private as private
from envs.running_stats import RunningMeanStd
from modules.tensor_form import PolicyForm, ValueForm, tensor_form


def gamma_t(done: torch.Tensor, gamma: float) -> torch.Tensor:
    """γ^t for each step of [T, 1] ``done`` flags, t counted from the start of the step's episode."""
    done = done.reshape(-1)
    idx = torch.arange(done.numel())
    starts = torch.zeros_like(done)
    starts[0] = True
    starts[1:] = done[:-1]
    t = idx - torch.cummax(torch.where(starts, idx, torch.zeros_like(idx)), 0).values
    return torch.pow(gamma, t.to(torch.float32)).unsqueeze(-1)


class PolicyGradientLoss(nn.Module):
    """−mean_t(log π_θ(a_t|s_t) · A_t) − c_H · mean_t H(π_θ(·|s_t)), with A_t read from ``advantage``.

    For REINFORCE A_t = γ^t G_t (book 9.3). Outputs ``loss_objective``, ``loss_entropy`` and ``entropy``."""

    def __init__(self, actor, entropy_coef: float = 0.0):
        super().__init__()
        self.actor = actor
        self.entropy_coef = entropy_coef

    def forward(self, td: TensorDictBase) -> TensorDict:
        dist = self.actor.get_dist(td)
        log_prob = dist.log_prob(td["action"])  # [B]
        advantage = td["advantage"].reshape(log_prob.shape).detach()
        entropy = dist.entropy().mean()
        out = TensorDict(loss_objective=-(log_prob * advantage).mean(), entropy=entropy.detach())
        if self.entropy_coef:
            out["loss_entropy"] = -self.entropy_coef * entropy  # a bonus: higher entropy lowers the loss
        return out


class ReturnScaler(nn.Module):
    """r_t / std(G) with G the running discounted return of each env (G ← γ G + r_t, reset at episode ends),
    as gymnasium's NormalizeReward: rewards keep their sign and mean, returns get a unit scale (MuJoCo PPO).

    The state_dict holds the statistics of G (``stats.*``) and each env's running G (``_extra_state``), so a
    run resumed mid-episode scales as the uninterrupted one."""

    def __init__(self, gamma: float):
        super().__init__()
        self.gamma = gamma
        self.g = torch.zeros(0)  # each env's running return, [num_envs] once the first batch is seen
        self.stats = RunningMeanStd()

    def clear(self) -> None:
        """New episodes in every env: the running returns restart at 0."""
        self.g = torch.zeros(0)

    def get_extra_state(self) -> dict:
        return {"g": self.g.clone()}

    def set_extra_state(self, state: dict) -> None:
        self.g = state["g"].clone()

    @torch.no_grad()
    def forward(self, reward: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        """``reward``, ``done``: [N, T, 1] (env, time); returns the scaled rewards."""
        if self.g.shape != reward.shape[:1]:
            self.g = torch.zeros(reward.shape[0])
        returns = []
        for t in range(reward.shape[1]):
            self.g = self.gamma * self.g + reward[:, t, 0]
            returns.append(self.g.clone())
            self.g = self.g * (~done[:, t, 0])
        self.stats.update(torch.stack(returns))
        return reward / torch.sqrt(self.stats.var + 1e-8).to(reward.dtype)


class LeanClipPPOLoss(ClipPPOLoss):
    """TorchRL's ClipPPOLoss (the same constructor, value estimator, keys and clip-ε buffer) whose forward
    computes only what the update needs:

        ρ_t = π_θ(a_t|s_t) / π_θ_old(a_t|s_t)
        loss_objective = −mean min(ρ_t A_t, clip(ρ_t, 1 − ε, 1 + ε) A_t)
        loss_entropy = −c_H mean H(π_θ(·|s_t)),   loss_critic = c_V mean (V_w(s_t) − target)²  (or Huber)

    and logs clip_fraction, kl_approx, entropy and explained_variance. What it leaves out, per minibatch: the
    batch clone, the ESS and max/mean ratio diagnostics and the functional parameter swap (it is built with
    functional=False: the actor's and critic's own parameters are the loss's).

    Fast path (``use_fast_path``, the run's --fast-path decision; undecided, the first forward decides as auto):
    where π_θ and V_w declare tensor forms (modules/tensor_form.py), forward calls those on the minibatch's
    tensors and builds π_θ(·|s_t) as the actor would, without the TensorDict modules' bookkeeping; otherwise it
    calls the modules on the TensorDict, with TorchRL's functions. tests/unit/test_pg_parts.py checks that both
    paths and ClipPPOLoss give the same losses and gradients on the same batch, clipped and not."""

    def __init__(self, actor, critic, **kwargs):
        for option in ("normalize_advantage", "clip_value", "functional", "advantage_norm"):
            if kwargs.get(option):
                raise ValueError(f"LeanClipPPOLoss does not take {option} (use ClipPPOLoss)")
        if kwargs.get("reduction") not in (None, "mean"):
            raise ValueError(f"LeanClipPPOLoss averages its losses; reduction={kwargs['reduction']!r} needs "
                             "ClipPPOLoss")
        kwargs.pop("functional", None)
        super().__init__(actor, critic, functional=False, **kwargs)
        self._forms = None  # (PolicyForm, ValueForm | None) on the fast path, False off it; None: undecided

    def fast_path_why_not(self) -> str | None:
        """Why forward cannot run on tensors (None: it can): the networks' forms, and settings it does not
        compute on tensors."""
        if self.delay_actor or self.max_importance_ratio is not None or private.per_head_entropy_weights(self):
            return "a delayed actor, an importance-ratio cap or per-head entropy weights need TorchRL's functions"
        if private.changes_clip_ppo_parts(self):
            return f"{type(self).__name__} changes one of TorchRL's parts, which the modules' path calls"
        if not isinstance(tensor_form(self.actor_network), PolicyForm):
            return "the actor declares no tensor form of π_θ (modules/tensor_form.py)"
        critic = tensor_form(self.critic_network) if private.has_critic(self) else None
        if private.has_critic(self) and not (isinstance(critic, ValueForm)
                                             and critic.value_key == self.tensor_keys.value):
            return f"the critic declares no tensor form of V_w writing {self.tensor_keys.value!r}"
        return None

    def use_fast_path(self, on: bool) -> None:
        critic = tensor_form(self.critic_network) if private.has_critic(self) else None
        self._forms = (tensor_form(self.actor_network), critic) if on else False

    def _fast_forms(self):
        if self._forms is None:  # (a loss used outside a run: decided once, as --fast-path auto would)
            self.use_fast_path(self.fast_path_why_not() is None)
        return self._forms or None

    def minibatch_keys(self) -> tuple | None:
        """The keys forward reads from a minibatch on tensors (None: any key), so that the update indexes only
        these (recipes/common/on_policy.update_on_batch)."""
        forms = self._fast_forms()
        if forms is None:
            return None
        keys = self.tensor_keys  # (with the mask keys ClipPPOLoss would honour, so that forward can refuse them)
        return (forms[0].in_key, keys.action, keys.sample_log_prob, keys.advantage,
                *((keys.value_target,) if private.has_critic(self) else ()), *private.mask_keys(self))

    def forward(self, td: TensorDictBase) -> TensorDict:
        for key in private.mask_keys(self):
            if td.get(key, None) is not None:
                raise ValueError(f"LeanClipPPOLoss does not mask frames ({key!r} is in the batch); use ClipPPOLoss "
                                 "(--loss-impl torchrl)")
        forms = self._fast_forms()
        if forms is None:
            return self._forward_modules(td)
        pi, value = forms
        keys = self.tensor_keys
        advantage, action, prev_log_prob = td.get(keys.advantage), td.get(keys.action), td.get(keys.sample_log_prob)
        if prev_log_prob.requires_grad or action.requires_grad:
            raise RuntimeError(f"tensordict stored {keys.sample_log_prob} or {keys.action} requires grad.")
        obs = td.get(pi.in_key)
        dist = pi.distribution(obs)
        log_prob = dist.log_prob(action)
        log_weight, kl_approx = (log_prob - prev_log_prob).unsqueeze(-1), (prev_log_prob - log_prob).unsqueeze(-1)
        entropy = None
        if self.entropy_bonus:
            if not has_analytic_entropy(dist):
                return self._forward_modules(td)  # TorchRL estimates it by sampling
            entropy = dist.entropy()
            if not entropy.isfinite().all():
                return self._forward_modules(td)  # (as TorchRL does then)
            entropy = entropy.unsqueeze(-1)
        critic = None
        if value is not None:
            target, v = td.get(keys.value_target), value(td.get(value.in_key))  # G_t, V_w(s_t)
            critic = (self.critic_coeff * distance_loss(target, v, self.loss_critic_type),
                      self._explained_variance(target, v))
        return self._losses(log_weight, kl_approx, advantage, entropy, critic)

    def _explained_variance(self, target: torch.Tensor, value: torch.Tensor) -> torch.Tensor | None:
        """1 − Var(G − V) / Var(G) over the minibatch, as ClipPPOLoss logs it (None where it does not)."""
        if not self.log_explained_variance:
            return None
        with torch.no_grad():
            target, value = target.detach(), value.detach()
            eps = torch.finfo(target.dtype).eps
            return 1.0 - torch.var(target - value, correction=0, dim=0) / (torch.var(target, correction=0, dim=0) + eps)

    def _forward_modules(self, td: TensorDictBase) -> TensorDict:
        """The same losses, with π_θ and V_w called on the TensorDict through TorchRL's own functions."""
        td = td.copy()  # the critic writes V_w(s_t) into it: not into the caller's batch
        advantage = td.get(self.tensor_keys.advantage)
        log_weight, dist, kl_approx, _ = private.log_weight(self, td, advantage.shape[:-1])  # log ρ_t
        entropy = private.entropy(self, dist, advantage.shape[:-1]) if self.entropy_bonus else None
        critic = None
        if private.has_critic(self):
            loss_critic, _, ev = self.loss_critic(td)
            critic = loss_critic, ev
        return self._losses(log_weight, kl_approx, advantage, entropy, critic)

    def _losses(self, log_weight, kl_approx, advantage, entropy, critic) -> TensorDict:
        """L^CLIP from log ρ_t and A_t; the entropy and critic terms (c_V-weighted, per frame) averaged."""
        clipped = log_weight.clamp(*private.clip_bounds(self))  # log clip(ρ_t, 1 − ε, 1 + ε)
        gain = torch.minimum(log_weight.exp() * advantage, clipped.exp() * advantage)
        out = {"loss_objective": -gain.mean(), "kl_approx": kl_approx.detach().mean(),
               "clip_fraction": (clipped != log_weight).float().mean().detach()}
        if entropy is not None:
            out["entropy"] = entropy.detach().mean()
            out["loss_entropy"] = private.weighted_entropy_loss(self, entropy).mean()
        if critic is not None:
            loss_critic, ev = critic
            out["loss_critic"] = loss_critic.mean()
            if ev is not None:
                out["explained_variance"] = ev
        return TensorDict(out)
