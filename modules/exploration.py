"""The book's ε schedule: ε falls linearly from ε_start to ε_end over a budget, then stays at ε_end.

    eps = linear_epsilon(t / T, ε_start, ε_end)      # tabular runs: a tensor of progress values, one per run
    decay_epsilon(explore, frames)                   # a TorchRL EGreedyModule, after ``frames`` more frames

``decay_epsilon`` is ``EGreedyModule.step(frames)`` as one tensor operation on the same line: step repeats
ε ← max(ε_end, ε − (ε_init − ε_end) / annealing_num_steps) ``frames`` times in a Python loop (one small
op per frame) and in float32, so its ε drifts off the line (by ~1e-3 over 1e5 frames, ~1e-2 over 1e6);
decay_epsilon computes in float64 and only stores ε in float32 (off the line by ~5e-6 over 1e5 frames, ~1e-4 over 1e6).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from torchrl.modules import EGreedyModule


def linear_epsilon(progress: torch.Tensor, eps_start: float, eps_end: float) -> torch.Tensor:
    """ε goes from ε_start to ε_end as progress (t / T) goes from 0 to 1, and stays at ε_end after."""
    return eps_start + (eps_end - eps_start) * progress.clamp(0.0, 1.0)


@torch.no_grad()
def decay_epsilon(explore: EGreedyModule, frames: int) -> None:
    """Moves ``explore.eps`` ``frames`` frames further along its schedule, ``annealing_num_steps`` frames from
    ``eps_init`` to ``eps_end``. The progress so far is read off ε itself (in float64), so ε is the whole state
    (what EGreedyModule's state_dict holds)."""
    start, end = float(explore.eps_init), float(explore.eps_end)
    if start == end:
        return
    eps = explore.eps.to(torch.float64)
    progress = (start - eps) / (start - end) + frames / explore.annealing_num_steps
    explore.eps.copy_(linear_epsilon(progress, start, end))
