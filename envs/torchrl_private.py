"""Every private name of TorchRL and tensordict this project touches, in one place.

TorchRL has no public way to do a few things the project needs: run a Collector's rollout loop on tensors and
hand back the state it checkpoints, compute a ClipPPOLoss's terms without its diagnostics, build a TensorDict
without checks, map gymnasium spaces to specs, give an item of a prioritized sampler zero mass. Each is done
here, by a function named for what it does; the rest of the project calls these functions and never a private
name. ``PRIVATE_NAMES`` lists them all; tests/unit/test_torchrl_private.py checks each against the installed
TorchRL and tensordict, so that an upgrade that moves one fails there, by name, and nowhere else.

The methods a subclass must define to be a TorchRL env or transform (``EnvBase._step``, ``_reset``,
``_set_seed``; ``Transform._apply_transform``, ``_inv_apply_transform``) are TorchRL's documented extension
points; they are listed too, since a rename would break the project as surely.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import PrioritizedSampler
from torchrl.envs import EnvBase, Transform
from torchrl.envs.libs import gym as torchrl_gym
from torchrl.objectives import ClipPPOLoss, DQNLoss

# (owner, name, how it is used): the owner is a class or module; "instance" names are set in __init__
PRIVATE_NAMES = (
    (TensorDict, "_new_unsafe", "a TensorDict without checks (per step of a rollout)"),
    (Collector, "_carrier", "instance: the step the rollout carries over (observation, return, trajectory ids)"),
    (Collector, "_traj_pool", "instance: the pool new trajectory ids are drawn from"),
    (Collector, "_iter", "instance: the number of batches collected"),
    (Collector, "_frames", "instance: the number of frames collected"),
    (Collector, "_postproc", "instance: the batch's post-processing (drops private keys)"),
    (Collector, "_final_rollout", "instance: the preallocated buffers whose keys a batch keeps"),
    (ClipPPOLoss, "_clip_bounds", "log(1 − ε), log(1 + ε)"),
    (ClipPPOLoss, "_log_weight", "log ρ_t, π_θ and the KL estimate through the actor's TensorDict call"),
    (ClipPPOLoss, "_get_entropy", "H(π_θ(·|s_t)), sampled where there is no closed form"),
    (ClipPPOLoss, "_weighted_loss_entropy", "−c_H H, with per-head weights"),
    (ClipPPOLoss, "_loss_mask_keys", "the frame-mask keys ClipPPOLoss honours"),
    (ClipPPOLoss, "_get_cur_log_prob", "log π_θ(a_t|s_t) through the actor (a part a subclass may change)"),
    (ClipPPOLoss, "_critic_loss_inputs", "V_w(s_t) and its target (a part a subclass may change)"),
    (ClipPPOLoss, "_has_critic", "instance: whether the loss has a critic term (c_V > 0)"),
    (ClipPPOLoss, "_entropy_coeff_map", "instance: per-head entropy weights (None: one weight)"),
    (DQNLoss, "_reduce_loss", "the loss's reduction with importance weights"),
    (torchrl_gym, "_gym_to_torchrl_spec_transform", "a gymnasium space as a TorchRL spec"),
    (PrioritizedSampler, "_sum_tree", "instance: the sum tree of priorities"),
    (PrioritizedSampler, "_min_tree", "instance: the min tree of priorities"),
    (PrioritizedSampler, "_eps", "instance: the eps added to every priority"),
    (EnvBase, "_step", "extension point: an env's step"),
    (EnvBase, "_reset", "extension point: an env's reset"),
    (EnvBase, "_set_seed", "extension point: an env's seeding"),
    (Transform, "_apply_transform", "extension point: a transform on an entry"),
    (Transform, "_inv_apply_transform", "extension point: an inverse transform on an entry"),
)


# --- tensordict ------------------------------------------------------------------------------------------------
def unchecked_td(entries: dict, batch_size) -> TensorDict:
    """A TensorDict of ``entries`` (tensors or TensorDicts of that batch size) without the constructor's checks."""
    return TensorDict._new_unsafe(entries, batch_size=batch_size)


def transform_entry(transform: Transform, value):
    """A transform's forward on one entry (e.g. DoubleToFloat's cast), as its step applies it."""
    return transform._apply_transform(value)


# --- gymnasium specs -------------------------------------------------------------------------------------------
def gym_space_to_spec(space, device="cpu"):
    """TorchRL's spec for a gymnasium space, as GymWrapper builds it."""
    return torchrl_gym._gym_to_torchrl_spec_transform(space, device=device)


# --- Collector: the rollout state --------------------------------------------------------------------------------
def carried_step(collector: Collector) -> TensorDict:
    """The step a Collector carries from one batch to the next (what its next rollout starts from)."""
    return collector._carrier


def set_carried_step(collector: Collector, td: TensorDict) -> None:
    collector._carrier = td


def new_trajectory_ids(collector: Collector, n: int) -> torch.Tensor:
    """``n`` new trajectory ids from the Collector's pool (for envs whose episodes just ended)."""
    return collector._traj_pool.get_traj_and_increment(n)


def load_trajectory_pool(collector: Collector, state) -> None:
    collector._traj_pool.load_state_dict(state)


def kept_keys(collector: Collector):
    """The keys the Collector's preallocated buffers keep (None before its first batch: all of them)."""
    buffers = getattr(collector, "_final_rollout", None)
    return None if buffers is None else buffers.keys()


def count_batch(collector: Collector, frames: int) -> None:
    """Counts a batch collected outside the Collector's own loop, as its iterator counts one."""
    collector._iter += 1
    collector._frames += frames


def postprocess(collector: Collector, batch: TensorDict) -> TensorDict:
    """The Collector's post-processing of a batch (its private keys dropped)."""
    return collector._postproc(batch)


# --- ClipPPOLoss: the terms, without the diagnostics ---------------------------------------------------------------
def clip_bounds(loss: ClipPPOLoss) -> tuple:
    """(log(1 − ε), log(1 + ε)) of the loss's current clip ε."""
    return loss._clip_bounds


def log_weight(loss: ClipPPOLoss, td, adv_shape):
    """(log ρ_t, π_θ(·|s_t), KL estimate, …) with π_θ called on the TensorDict, as ClipPPOLoss computes them."""
    return loss._log_weight(td, adv_shape=adv_shape)


def entropy(loss: ClipPPOLoss, dist, adv_shape):
    return loss._get_entropy(dist, adv_shape=adv_shape)


def weighted_entropy_loss(loss: ClipPPOLoss, entropy_value):
    return loss._weighted_loss_entropy(entropy_value)


# The methods of ClipPPOLoss its modules' path calls: a subclass that changes one needs that path.
CLIP_PPO_PARTS = ("_log_weight", "_get_cur_log_prob", "_get_entropy", "loss_critic", "_critic_loss_inputs",
                  "_weighted_loss_entropy")


def changes_clip_ppo_parts(loss: ClipPPOLoss) -> bool:
    """Whether ``loss``'s class overrides one of ClipPPOLoss's parts (CLIP_PPO_PARTS)."""
    return any(getattr(type(loss), f) is not getattr(ClipPPOLoss, f) for f in CLIP_PPO_PARTS)


def mask_keys(loss: ClipPPOLoss) -> list:
    return list(loss._loss_mask_keys())


def has_critic(loss: ClipPPOLoss) -> bool:
    return loss._has_critic


def per_head_entropy_weights(loss: ClipPPOLoss):
    return loss._entropy_coeff_map


# --- DQNLoss ---------------------------------------------------------------------------------------------------------
def reduce_loss(loss: DQNLoss, value, *, tensordict, weights):
    """DQNLoss's reduction of per-sample losses, with importance weights where given."""
    return loss._reduce_loss(value, tensordict=tensordict, weights=weights)


# --- PrioritizedSampler ---------------------------------------------------------------------------------------------
def remove_from_sampling(sampler: PrioritizedSampler, index) -> None:
    """Items ``index`` get no sampling mass and leave the minimum (the trees' neutral values); overwriting a slot
    later gives it the default priority again."""
    sampler._sum_tree[index] = 0.0
    sampler._min_tree[index] = float("inf")


def priority_of(sampler: PrioritizedSampler, index: int) -> float:
    """Item ``index``'s entry in the sum tree: (p + eps) ** alpha."""
    return float(sampler._sum_tree[index])


def priority_eps(sampler: PrioritizedSampler) -> float:
    """The eps added to every priority."""
    return sampler._eps
