"""Whole episodes out of fixed-length collector batches, for the Monte Carlo methods (REINFORCE, linear MC).

    batcher = EpisodeBatcher()
    episodes = batcher.add(data)              # [num_envs, T] → the episodes that ended, back to back [M], or None
    for ep in split_episodes(episodes):       # one TensorDict [T_i] per episode, in order
        ...
    state = batcher.state_dict()              # the unfinished episodes, for a checkpoint; load_state_dict(state)

Each env's unfinished episode waits for the next batch. An episode that straddles two batches was acted by two
consecutive policies θ_k, θ_k+1 (the book updates after every episode, so its episodes use one θ). ``clear()``
forgets the unfinished episodes, for when the envs restart theirs (their returns would be unknown).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase


class EpisodeBatcher:
    """Turns [N, T] collector batches into batches of complete episodes, each ending at a done step."""

    def __init__(self):
        self.pending: list[TensorDictBase | None] = []  # per env: the steps of its unfinished episode

    def clear(self) -> None:
        self.pending = []

    def add(self, data: TensorDictBase) -> TensorDictBase | None:
        """The episodes that ended in ``data``, env by env, flattened to [M]; None if none ended."""
        if not self.pending:
            self.pending = [None] * data.shape[0]
        complete = []
        for i in range(data.shape[0]):
            seg = data[i] if self.pending[i] is None else torch.cat([self.pending[i], data[i]], 0)
            ends = seg["next", "done"].reshape(-1).nonzero()
            if ends.numel() == 0:
                self.pending[i] = seg
                continue
            cut = int(ends[-1]) + 1
            complete.append(seg[:cut])
            self.pending[i] = seg[cut:] if cut < seg.shape[0] else None
        return torch.cat(complete, 0) if complete else None

    def state_dict(self) -> dict:
        """A copy of the unfinished episodes (a list of TensorDicts or None, one per env; torch.save keeps them)."""
        return {"pending": [None if p is None else p.clone() for p in self.pending]}

    def load_state_dict(self, state: dict) -> None:
        self.pending = [None if p is None else p.clone() for p in state["pending"]]


def split_episodes(data: TensorDictBase) -> list[TensorDictBase]:
    """A flat [M] batch of whole episodes back to back (as ``EpisodeBatcher.add`` gives) → one [T_i] per episode."""
    ends = (data["next", "done"].reshape(-1).nonzero().squeeze(-1) + 1).tolist()
    return [data[start:end] for start, end in zip([0, *ends[:-1]], ends)]
