"""Chapter 6: tile coding, and the linear action-value function built on it.

    coder = TileCoder.cartpole()                         # the book's 8 tilings × 16 tiles over CartPole's ranges
    tiles = coder(obs)                                   # [..., 8] int64: the one active tile of each tiling
    q_net = LinearQ(coder, num_actions=2)                # Q(s, ·) = Σ_{i ∈ tiles(s)} w[i, ·], for QValueActor
    q_net = tile_coded_q("CartPole-v1", 8, 16, 2)        # the same for a gymnasium id, ConfigErrors for bad options
    TensorDictModule(coder, in_keys=["observation"], out_keys=["tiles"])   # as a TensorDict module

Tile coding (book 6.x, Sutton & Barto 9.5.4). Each dimension d is scaled to [0, n] tile widths over its range
[low_d, high_d] (values outside are clipped to the edge tiles). Tiling k is the n-tile grid shifted by
o_{k,d} = (k·(2d+1) mod K) / K of a tile width in dimension d: Sutton's asymmetric displacements (1, 3, 5, 7, …),
which spread the K tilings more evenly than shifting every dimension by the same amount. A shifted grid
needs n + 1 tiles per dimension to cover the range, so the active tile of tiling k is

    c_{k,d} = floor(u_d + o_{k,d}) ∈ {0, …, n},   index_k = k·(n+1)^D + Σ_d c_{k,d} (n+1)^d.

The feature vector x(s) is binary with exactly K ones (one tile per tiling), so a linear function
v(s) = wᵀx(s) is just the sum of K weights, and ∇_w v(s) = x(s): a semi-gradient step adds α δ to each of
the K active weights (Q moves by K α δ).

Index space: dense, K·(n+1)^D = 8·17⁴ = 668,168 tiles for CartPole (2.7 MB of float32 weights per action),
instead of the book's tiles3 hash table of 8192 entries. Dense indices need no hash, never collide and are
deterministic; the price, weights for tiles no state ever visits, is a few MB here. For many more
dimensions (n+1)^D explodes and a hash (tiles3's IHT) is the way out; ``TileCoder`` refuses index spaces
above ``MAX_TILES``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from envs.errors import ConfigError
from envs.gym_envs import check_env_id

# The book's CartPole ranges (linear_*_cartpole.py): cart position, cart velocity, pole angle, angular velocity.
CARTPOLE_LOW = (-4.8, -10.0, -0.25, -10.0)
CARTPOLE_HIGH = (4.8, 10.0, 0.25, 10.0)
MAX_TILES = 50_000_000  # a dense index space larger than this (200 MB of weights per action) needs hashing


class TileCoder(nn.Module):
    """Observation [..., D] (float) → indices of the active tiles [..., K] (int64), one per tiling."""

    def __init__(self, low, high, num_tilings: int = 8, num_tiles: int = 16):
        super().__init__()
        low, high = torch.as_tensor(low, dtype=torch.float64), torch.as_tensor(high, dtype=torch.float64)
        if low.shape != high.shape or low.dim() != 1 or not bool((high > low).all()):
            raise ValueError(f"need 1-d ranges with high > low, got low={low.tolist()} high={high.tolist()}")
        if num_tilings < 1 or num_tiles < 1:
            raise ValueError(f"num_tilings and num_tiles must be >= 1, got {num_tilings}, {num_tiles}")
        D, K, n = low.numel(), num_tilings, num_tiles
        self.num_dims, self.num_tilings, self.num_tiles = D, K, n
        self.num_features = K * (n + 1) ** D
        if self.num_features > MAX_TILES:
            raise ValueError(f"{K} tilings × {n + 1}^{D} tiles = {self.num_features} is too many for a dense "
                             f"index space (at most {MAX_TILES}); use fewer tiles or tilings")
        self.register_buffer("low", low.float())
        self.register_buffer("scale", (n / (high - low)).float())  # tiles per unit of each dimension
        k, d = torch.arange(K).unsqueeze(1), torch.arange(D).unsqueeze(0)
        self.register_buffer("offset", ((k * (2 * d + 1)) % K).float() / K)  # o_{k,d} in tile widths, [K, D]
        self.register_buffer("stride", (n + 1) ** torch.arange(D))  # place value of dimension d, [D]
        self.register_buffer("base", torch.arange(K) * (n + 1) ** D)  # first index of tiling k, [K]

    @classmethod
    def cartpole(cls, num_tilings: int = 8, num_tiles: int = 16) -> "TileCoder":
        """The book's CartPole coder: 8 tilings × 16 tiles over ±4.8, ±10, ±0.25, ±10."""
        return cls(CARTPOLE_LOW, CARTPOLE_HIGH, num_tilings, num_tiles)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        u = ((obs.float() - self.low) * self.scale).clamp(0.0, float(self.num_tiles))  # [..., D] in tile widths
        c = torch.floor(u.unsqueeze(-2) + self.offset).long()  # [..., K, D] tile coordinates in {0, …, n}
        return (c * self.stride).sum(-1) + self.base  # [..., K]

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        """The binary feature vector x(s) [..., num_features] (dense; for inspection and small tests)."""
        tiles = self(obs)
        return torch.zeros(*tiles.shape[:-1], self.num_features).scatter_(-1, tiles, 1.0)


class LinearQ(nn.Module):
    """Q(s, a) = Σ_{i ∈ tiles(s)} w[i, a]: one weight per (tile, action), summed over the K active tiles.

    ``forward(obs) → [..., num_actions]``, so it is the Q-network of a ``QValueActor`` and DQNLoss trains it.
    The weights start at 0 (the book's ``np.zeros``). ``sparse=True`` gives sparse gradients: an update
    touches only the K·B weights of a batch of B states, not all num_features·A of them (torch.optim.SGD
    accepts sparse gradients; Adam and gradient clipping do not).
    """

    def __init__(self, coder: TileCoder, num_actions: int, *, sparse: bool = True):
        super().__init__()
        self.coder, self.sparse = coder, sparse
        self.w = nn.Parameter(torch.zeros(coder.num_features, num_actions))  # w[tile, action]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        tiles = self.coder(obs)
        flat = tiles.reshape(-1, tiles.shape[-1])
        q = F.embedding_bag(flat, self.w, mode="sum", sparse=self.sparse)  # Σ_i w[i, ·] over the active tiles
        return q.reshape(*tiles.shape[:-1], self.w.shape[1])


def observation_range(env_id: str) -> tuple[list[float], list[float]]:
    """The tile coder's [low, high] per dimension: the book's ranges on CartPole, else the observation bounds."""
    if env_id.startswith("CartPole"):
        return list(CARTPOLE_LOW), list(CARTPOLE_HIGH)
    probe = check_env_id(env_id)
    space = probe.observation_space
    probe.close()
    if not (isinstance(space, gym.spaces.Box) and space.shape and len(space.shape) == 1
            and np.isfinite(space.low).all() and np.isfinite(space.high).all()):
        raise ConfigError("env", env_id, f"tile coding needs a bounded vector observation, {env_id} has {space}; "
                          "try CartPole-v1 or MountainCar-v0")
    return space.low.tolist(), space.high.tolist()


def tile_coded_q(env_id: str, num_tilings: int, num_tiles: int, num_actions: int) -> LinearQ:
    """Q(s, ·; w) = Σ_{i ∈ tiles(s)} w[i, ·] over ``env_id``'s observation range, w = 0 at the start.

    A ConfigError names --env for an unbounded or non-vector observation, --num-tiles for too many tiles."""
    low, high = observation_range(env_id)
    size = num_tilings * (num_tiles + 1) ** len(low)
    if size > MAX_TILES:
        raise ConfigError("num_tiles", num_tiles, f"{num_tilings} tilings × {num_tiles + 1}^{len(low)} "
                          f"tiles of {env_id} is {size} weights per action, above the dense limit {MAX_TILES}")
    return LinearQ(TileCoder(low, high, num_tilings, num_tiles), num_actions)
