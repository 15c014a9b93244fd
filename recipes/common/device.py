"""--device: where a deep recipe's networks, losses and updates run. Environments always step on the CPU; the
collector acts with the policy on the device and keeps the batches it returns on the CPU, and the learner moves
each batch (or replay minibatch) to the device for the update.

    device = resolve_device(cfg.device)   # auto: cuda when torch sees one, else cpu
    actor.to(device)                      # before the loss is built, so the loss's parameters are the actor's

On the CPU every move is a no-op, so ``--device cpu`` and ``auto`` on a machine without a GPU compute the same,
bit for bit, as the recipes did before they had the option.
"""

from __future__ import annotations

from typing import Literal, get_args

import torch

from envs.errors import ConfigError

Device = Literal["auto", "cpu", "cuda"]


def resolve_device(name: str) -> torch.device:
    """auto → cuda if torch sees a GPU, else cpu; cpu/cuda as given."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def check_device(cfg) -> None:
    """A ConfigError naming --device when it asks for a GPU that is not there."""
    if cfg.device not in get_args(Device):
        raise ConfigError("device", cfg.device, f"must be one of {', '.join(get_args(Device))}")
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device", cfg.device,
                          "no CUDA device here (torch.cuda.is_available() is False); use auto or cpu")


def to_device(td, device: torch.device):
    """``td`` on ``device``; on the CPU ``td`` itself (every batch comes from the CPU)."""
    return td if device.type == "cpu" else td.to(device, non_blocking=True)
