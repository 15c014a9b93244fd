"""PPO with two value heads (book 13): an extrinsic stream that ends with episodes and an intrinsic one that never
does, each with its own GAE, mixed into one advantage.

    critic = two_head_critic(obs_dim, hidden=(64, 64))          # writes state_value_ext and state_value_int
    estimate_two_streams(data, critic, gamma_ext=0.99, gamma_int=0.99, lmbda=0.95, c_ext=2.0, c_int=1.0)
    loss = RNDPPOLoss(actor, critic, rnd, clip_epsilon=0.1, entropy_coef=0.001, value_coef=0.5)

    A_ext = GAE(γ_ext, λ) of r_ext with V_ext; a terminal step does not bootstrap (a truncated one does)
    A_int = GAE(γ_int, λ) of r_int with V_int, ignoring episode ends: curiosity carries over into the next episode
    A_t = c_ext A_ext + c_int A_int (book: 2 and 1)
    loss = L^CLIP(A_t) − c_H H(π) + c_V [(V_ext − G_ext)² + (V_int − G_int)²] + mean e(s')   (the predictor's MSE)

The clipped surrogate and its entropy bonus are TorchRL's ClipPPOLoss (given A_t, it needs no critic); the two
value heads, the mixing and the predictor's term are what the book adds.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value.functional import generalized_advantage_estimate as gae

from modules.networks import Scale255
from modules.policies import orthogonal, policy_head, probabilistic_actor
from modules.rnd import RNDReward, orthogonal_all

VALUE_KEYS = ("state_value_ext", "state_value_int")


class TwoHeads(nn.Module):
    """h → (V_ext(h), V_int(h)): one linear layer with two outputs, split."""

    def __init__(self, torso: nn.Module | None, width: int):
        super().__init__()
        self.torso = torso if torso is not None else nn.Identity()
        self.head = orthogonal(nn.Linear(width, 2), 1.0)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        v = self.head(self.torso(x))
        return v[..., :1], v[..., 1:]


def two_head_critic(torso: nn.Module | None, width: int, in_key: str = "observation") -> TensorDictModule:
    """V_ext and V_int on a torso (an MLP of its own, or features shared with π)."""
    return TensorDictModule(TwoHeads(torso, width), in_keys=[in_key], out_keys=list(VALUE_KEYS))


class Residual(nn.Module):
    """h + ReLU(W h + b): the book's 448-wide branch of π and of V on the shared features."""

    def __init__(self, width: int = 448):
        super().__init__()
        self.fc = orthogonal(nn.Linear(width, width), 0.1)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return h + torch.relu(self.fc(h))


class Frames(nn.Module):
    """Runs a CNN on frames [..., C, H, W] with any leading dims (nn.Conv2d takes exactly one)."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.net(x.reshape(-1, *x.shape[-3:]))
        return out.reshape(*x.shape[:-3], *out.shape[1:])


def book_atari_torso() -> nn.Module:
    """uint8 4×84×84 → 448 features: conv 32·8/4, 64·4/2, 64·3/1 (ReLU), FC 256, FC 448, orthogonal init."""
    net = nn.Sequential(Scale255(), nn.Conv2d(4, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
                        nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten(), nn.Linear(3136, 256), nn.ReLU(),
                        nn.Linear(256, 448), nn.ReLU())
    return Frames(orthogonal_all(net))


def book_atari_actor_critic(env):
    """(π_θ, V_ext/V_int) of the book's Montezuma agent: one CNN torso, then a residual 448 branch each."""
    torso = book_atari_torso()
    branch = Residual()  # (before π's head: the initialisation order is the seed's)
    layer, out_keys, dist = policy_head(env, 448)
    actor = probabilistic_actor(env, nn.Sequential(nn.Sequential(torso, branch), layer), "pixels", out_keys, dist)
    return actor, two_head_critic(nn.Sequential(torso, Residual()), 448, in_key="pixels")


@torch.no_grad()
def estimate_two_streams(data: TensorDictBase, critic, *, gamma_ext: float, gamma_int: float, lmbda: float,
                         c_ext: float, c_int: float) -> None:
    """Writes advantage = c_ext A_ext + c_int A_int and the value targets G_ext, G_int into a batch [N, T]."""
    critic(data)
    critic(data.get("next"))
    v_ext, v_int = (data.get(k) for k in VALUE_KEYS)
    nv_ext, nv_int = (data.get(("next", k)) for k in VALUE_KEYS)
    done, terminated = data.get(("next", "done")), data.get(("next", "terminated"))
    a_ext, g_ext = gae(gamma_ext, lmbda, v_ext, nv_ext, data.get(("next", "reward")), done, terminated)
    never = torch.zeros_like(done)  # the intrinsic stream: no episode ends, bootstrap everywhere
    a_int, g_int = gae(gamma_int, lmbda, v_int, nv_int, data.get(("next", "intrinsic_reward")), never, never)
    data.update({"advantage": c_ext * a_ext + c_int * a_int, "advantage_ext": a_ext, "advantage_int": a_int,
                 "value_target_ext": g_ext, "value_target_int": g_int})


class RNDPPOLoss(nn.Module):
    """Clipped PPO + entropy (TorchRL), the two value losses, and the RND predictor's loss."""

    def __init__(self, actor, critic: TensorDictModule, rnd: RNDReward, *, clip_epsilon: float, entropy_coef: float,
                 value_coef: float):
        super().__init__()
        self.ppo = ClipPPOLoss(actor, None, clip_epsilon=clip_epsilon, entropy_bonus=entropy_coef > 0,
                               entropy_coeff=entropy_coef)
        self.critic, self.rnd, self.value_coef = critic, rnd, value_coef

    @property
    def clip_epsilon(self) -> torch.Tensor:  # what ppo.set_clip schedules
        return self.ppo.clip_epsilon

    def forward(self, td: TensorDictBase) -> TensorDict:
        out = self.ppo(td)
        values = self.critic(td.select(*self.critic.in_keys).clone(False))
        for k, stream in zip(VALUE_KEYS, ("ext", "int")):
            err = values.get(k) - td.get(f"value_target_{stream}")
            out.set(f"loss_value_{stream}", self.value_coef * err.pow(2).mean())
        out.set("loss_rnd", self.rnd.loss(td))  # trains f̂ towards f on the states of this minibatch
        for k, v in self.rnd.last_stats.items():  # (logged with the losses: r_int of the current batch)
            out.set(k, torch.tensor(v))
        return out
