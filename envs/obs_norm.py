"""Observation normalisation for batched envs (book ch 10: gymnasium's NormalizeObservation, then clip ±10).

    norm = RunningObsNorm(obs_dim)                    # training env: updates mean/var with every new observation
    frozen = RunningObsNorm(obs_dim, frozen=True)     # evaluation env: normalises, never updates
    frozen.load_state_dict(norm.state_dict())         # the training statistics, as they are now

TorchRL's VecNormV2 is marked experimental for batched envs, and on a partial reset it updates its statistics
with the whole batch again, counting the envs that did not reset twice. This transform counts each
observation once: every step's new observations, and at a reset only those of the envs that were reset.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from envs.running_stats import RunningMeanStd


class RunningObsNorm(Transform):
    """(o − mean) / sqrt(var + 1e-8), clipped to ±clip, with mean and var over all observations seen so far
    (``stats``, a RunningMeanStd: its buffers are this transform's state_dict)."""

    def __init__(self, obs_dim: int, *, key: str = "observation", clip: float = 10.0, frozen: bool = False):
        super().__init__(in_keys=[key], out_keys=[key])
        self.key, self.clip, self.frozen = key, clip, frozen
        self.stats = RunningMeanStd((obs_dim,))
        self.seen: RunningMeanStd | None = None  # set: also gathers what it sees, frozen or not (distributed actors)

    def update(self, x: torch.Tensor) -> None:
        """Merges a batch [B, D] into the running mean/var (a frozen transform keeps its statistics)."""
        if not self.frozen:
            self.stats.update(x)
        if self.seen is not None:
            self.seen.update(x)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, var = self.stats.mean.to(x.dtype), self.stats.var.to(x.dtype)
        return ((x - mean) / torch.sqrt(var + 1e-8)).clamp(-self.clip, self.clip)

    def observe(self, obs: torch.Tensor, reset: torch.Tensor | None = None) -> torch.Tensor:
        """An env step's new observations [N, D] (``reset`` [N] given: a partial reset's, of which only the reset
        envs' are counted) into the statistics, then all of them normalised."""
        self.update(obs if reset is None else obs[reset.reshape(obs.shape[:-1])])
        return self.normalize(obs)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict.set(self.key, self.observe(next_tensordict.get(self.key)))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        mask = tensordict.get("_reset", None) if tensordict is not None else None
        return tensordict_reset.set(self.key, self.observe(tensordict_reset.get(self.key), mask))

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:  # outside an env (e.g. a stored batch)
        return tensordict.set(self.key, self.normalize(tensordict.get(self.key)))
