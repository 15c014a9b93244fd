"""Random network distillation (book 13): curiosity as the error of predicting a fixed random network.

    rnd = RNDReward(*rnd_mlp(obs_dim), obs_shape=(obs_dim,))      # vector observations
    rnd = RNDReward(*rnd_cnn(), obs_shape=(1, 84, 84), last_frame=True, in_key=("next", "pixels"))   # Atari
    rnd(batch)                      # writes ("next", "intrinsic_reward") [N, T, 1]; a collector postproc works too
    loss = rnd.loss(batch)          # the predictor's MSE on the batch's next observations (the target is frozen)

For each next state s' (normalised per feature by running mean/std, clipped to ±5):
    e(s') = ‖f̂(s') − f(s')‖² / d        f: the target, random and never trained; f̂: the predictor, trained on e
    r_int = e(s') / σ_R                  σ_R: the running std of the discounted intrinsic return
                                         R_t = γ_int R_{t−1} + e_t per env, across episode ends (non-episodic)
States seen often are predicted well (e small); a novel state is not, so its bonus stays high.
``reward_norm="batch"``: σ_R from the current batch's returns only. Over a long run the running σ_R remembers the
large errors of the first batches and shrinks later bonuses towards 0; the batch σ_R keeps their scale.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from envs.running_stats import RunningMeanStd

REWARD_NORMS = ("running", "batch")


def orthogonal_all(module: nn.Module, gain: float = 2 ** 0.5) -> nn.Module:
    """Orthogonal weights (``gain``) and zero biases for every linear and conv layer of ``module``."""
    for m in module.modules():
        if isinstance(m, (nn.Linear, nn.Conv2d)):
            nn.init.orthogonal_(m.weight, gain=gain)
            nn.init.zeros_(m.bias)
    return module


def rnd_mlp(in_features: int, hidden: int = 64, embed: int = 64) -> tuple[nn.Module, nn.Module]:
    """(target f, predictor f̂) for vector observations; the predictor is one layer deeper than the target."""
    target = nn.Sequential(nn.Linear(in_features, hidden), nn.ReLU(), nn.Linear(hidden, embed))
    predictor = nn.Sequential(nn.Linear(in_features, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                              nn.Linear(hidden, embed))
    return orthogonal_all(target), orthogonal_all(predictor)


def _rnd_convs() -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(1, 32, 8, 4), nn.LeakyReLU(), nn.Conv2d(32, 64, 4, 2), nn.LeakyReLU(),
                         nn.Conv2d(64, 64, 3, 1), nn.LeakyReLU(), nn.Flatten())


def rnd_cnn(embed: int = 512) -> tuple[nn.Module, nn.Module]:
    """The book's Atari networks on the last 84×84 frame: target = LeakyReLU convs → Linear 512; predictor = the
    same convs → 512 → 512 → 512."""
    target = nn.Sequential(_rnd_convs(), nn.Linear(3136, embed))
    predictor = nn.Sequential(_rnd_convs(), nn.Linear(3136, 512), nn.ReLU(), nn.Linear(512, 512), nn.ReLU(),
                              nn.Linear(512, embed))
    return orthogonal_all(target), orthogonal_all(predictor)


class RNDReward(TensorDictModuleBase):
    """Writes ``("next", "intrinsic_reward")`` into a batch [N, T] and owns what RND learns and normalises:
    the predictor f̂ (trained), the target f (frozen), the observation statistics and σ_R."""

    def __init__(self, target: nn.Module, predictor: nn.Module, *, obs_shape, in_key=("next", "observation"),
                 gamma: float = 0.99, clip: float = 5.0, last_frame: bool = False, reward_norm: str = "running"):
        super().__init__()
        if reward_norm not in REWARD_NORMS:
            raise ValueError(f"reward_norm must be one of {REWARD_NORMS}, got {reward_norm!r}")
        self.in_keys, self.out_keys = [in_key], [("next", "intrinsic_reward")]
        self.target, self.predictor = target, predictor
        for p in self.target.parameters():
            p.requires_grad_(False)  # f stays the random function it started as
        self.obs_stats = RunningMeanStd(tuple(obs_shape))
        self.return_stats = RunningMeanStd()
        self.gamma, self.clip, self.last_frame, self.reward_norm = gamma, clip, last_frame, reward_norm
        self.running_return: torch.Tensor | None = None  # R per env, carried from batch to batch
        self.last_stats: dict[str, float] = {}

    # --- normalisation and the prediction error --------------------------------------------------
    def _input(self, obs: torch.Tensor) -> torch.Tensor:
        if self.last_frame:  # Atari: the last of the stacked frames
            obs = obs[..., -1:, :, :]
        return obs.to(torch.float32)

    def update_obs_stats(self, obs: torch.Tensor) -> None:
        """Merges observations [..., *obs_shape] into the running statistics (also: the random-step warm-up)."""
        self.obs_stats.update(self._input(obs))

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        x = self._input(obs)
        mean, var = self.obs_stats.mean.to(x.dtype), self.obs_stats.var.to(x.dtype)
        return ((x - mean) / torch.sqrt(var + 1e-8)).clamp(-self.clip, self.clip)

    def error(self, obs: torch.Tensor) -> torch.Tensor:
        """e(s') per observation [...]: the mean squared error of f̂ against f (with the gradient of f̂)."""
        x = self.normalize(obs)
        lead = x.shape[:x.dim() - self.obs_stats.mean.dim()]
        x = x.reshape(-1, *self.obs_stats.mean.shape)
        with torch.no_grad():
            f = self.target(x)
        return (self.predictor(x) - f).pow(2).mean(-1).reshape(lead)

    def loss(self, td: TensorDictBase) -> torch.Tensor:
        """The predictor's loss on a (mini)batch: the mean of e(s') over its next observations."""
        return self.error(td.get(self.in_keys[0])).mean()

    # --- the intrinsic reward ---------------------------------------------------------------------
    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get(self.in_keys[0])  # [N, T, *obs_shape]
        e = self.error(obs)  # [N, T]
        n, t = e.shape
        if self.running_return is None or self.running_return.shape[0] != n:
            self.running_return = torch.zeros(n, dtype=torch.float64, device=e.device)
        self.running_return = self.running_return.to(e.device)  # (a checkpoint is loaded on the CPU)
        returns = torch.empty(n, t, dtype=torch.float64, device=e.device)
        for i in range(t):  # R_t = γ_int R_{t−1} + e_t, through episode ends (the intrinsic stream never ends)
            self.running_return = self.gamma * self.running_return + e[:, i]
            returns[:, i] = self.running_return
        self.return_stats.update(returns)
        var = self.return_stats.var if self.reward_norm == "running" else returns.var(unbiased=False)
        r_int = e / torch.sqrt(var + 1e-8).to(e.dtype)
        td.set(self.out_keys[0], r_int.unsqueeze(-1))
        self.update_obs_stats(obs)  # after the rewards: a state is novel the first time it is seen
        self.last_stats = {"intrinsic_reward": float(r_int.mean()), "intrinsic_return": float(returns.mean()),
                           "prediction_error": float(e.mean())}
        return td

    def get_extra_state(self) -> dict:
        return {"running_return": self.running_return}

    def set_extra_state(self, state: dict) -> None:
        self.running_return = state["running_return"]
