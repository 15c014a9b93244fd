"""AlphaZero's training data (book 14.3): positions of finished self-play games in a TorchRL replay buffer, and the
board's 8 symmetries as augmentation.

A position is stored compactly, as the stones of the last 8 boards from the view of the player to move (int8:
+1 own, −1 opponent, 0 empty), whether black is to move, the search's visit distribution π (float16) and the
game's outcome z for the player to move (+1, −1, 0). 1M Go 9×9 positions take about 0.8 GB; the 17 float32
planes the network reads are built at sampling time (``observation``).

    buffer = position_buffer(capacity=250_000, batch_size=256)
    buffer.extend(positions)                         # a TensorDict [P] from self_play.play_games
    batch = augment(buffer.sample(), board_size=9)   # one of the 8 symmetries per position, π moved with the board
    logits, v = net(batch["observation"])
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer


def position_buffer(capacity: int, batch_size: int) -> ReplayBuffer:
    """Uniform replay over positions (the book: 12.5M Go positions, 2.25M Gomoku), oldest overwritten first."""
    return ReplayBuffer(storage=LazyTensorStorage(capacity), sampler=RandomSampler(), batch_size=batch_size)


def positions(stones, black_to_play, pi, z, policy_weight=None) -> TensorDict:
    """A TensorDict [P] of positions from numpy arrays: stones (P, 8, N, N) int8, black_to_play (P,), π (P, A),
    z (P,), and with playout caps policy_weight (P,): 1 where π is a policy target, 0 where only z trains (a fast
    search's move; without the key every π is a target)."""
    stones = torch.as_tensor(stones, dtype=torch.int8)
    out = TensorDict({"stones": stones, "black_to_play": torch.as_tensor(black_to_play, dtype=torch.bool),
                      "pi": torch.as_tensor(pi, dtype=torch.float16), "z": torch.as_tensor(z, dtype=torch.float32)},
                     batch_size=[stones.shape[0]])
    if policy_weight is not None:
        out["policy_weight"] = torch.as_tensor(np.asarray(policy_weight), dtype=torch.float32)
    return out


def observation(stones: torch.Tensor, black_to_play: torch.Tensor) -> torch.Tensor:
    """(P, 17, N, N) float32: [own_t, opp_t, …, own_t−7, opp_t−7, to-play], the planes of BatchedBoard.observation."""
    P, H, N, _ = stones.shape
    planes = torch.stack([stones == 1, stones == -1], dim=2).reshape(P, 2 * H, N, N)
    to_play = black_to_play.view(P, 1, 1, 1).expand(P, 1, N, N)
    return torch.cat([planes, to_play], dim=1).float()


def dihedral(grid: torch.Tensor, k: int) -> torch.Tensor:
    """Symmetry k of the 8 of a square board on the last two dims: rotate k mod 4 quarter turns, then mirror if
    k ≥ 4."""
    grid = torch.rot90(grid, k % 4, dims=(-2, -1))
    return torch.flip(grid, dims=(-1,)) if k >= 4 else grid


def transform_pi(pi: torch.Tensor, k: int, board_size: int) -> torch.Tensor:
    """π (P, A) moved with the board by symmetry k; a pass (Go's last action) stays where it is."""
    N2 = board_size * board_size
    points = dihedral(pi[:, :N2].reshape(-1, board_size, board_size), k).reshape(-1, N2)
    return torch.cat([points, pi[:, N2:]], dim=1)


def augment(batch: TensorDict, board_size: int, generator: torch.Generator | None = None) -> TensorDict:
    """A copy of ``batch`` with one uniformly drawn symmetry applied to each position (stones and π alike), and the
    network's input planes as "observation"."""
    ks = torch.randint(0, 8, (batch.shape[0],), generator=generator)
    stones, pi = batch["stones"].clone(), batch["pi"].float().clone()
    for k in range(1, 8):
        idx = (ks == k).nonzero().squeeze(-1)
        if len(idx):
            stones[idx] = dihedral(stones[idx], k)
            pi[idx] = transform_pi(pi[idx], k, board_size)
    out = TensorDict({"observation": observation(stones, batch["black_to_play"]), "pi": pi, "z": batch["z"],
                      "symmetry": ks}, batch_size=batch.batch_size)
    if "policy_weight" in batch.keys():  # playout caps (without them every π is a target)
        out["policy_weight"] = batch["policy_weight"]
    return out
