"""A gymnasium vector env as one TorchRL env, with only the per-step work the recipes need.

TorchRL's ``GymWrapper`` over a ``SyncVectorEnv`` works for any env, and pays for it on every step: every
``info`` entry becomes a tensor (MuJoCo's x_position, ALE's frame numbers, ...), a terminal-observation reader
walks the envs one by one, and a ``VecGymEnvTransform`` memoises the reset observations. On a cheap env such
as CartPole that work costs several times gymnasium's own step. ``VecGymEnv`` keeps the same keys, specs and data:

    observation     s_{t+1}; for an env that just ended, its last observation (gymnasium's final_obs), so
                    V(s_T) of a truncated episode is the real one
    reward, done, terminated, truncated   [N, 1]
    info_keys       only the info entries asked for (e.g. Atari's life_lost)

and the observations that start the next episodes are kept for the partial reset that follows a done, which
TorchRL's ``step_and_maybe_reset`` asks for. Gymnasium runs in SAME_STEP autoreset mode, so a done env is reset
inside the step that ended it, as before. ``tests/envs/test_vec_gym.py`` checks that it gives the same
transitions as ``GymWrapper`` with the same seeds and actions.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from envs.torchrl_private import gym_space_to_spec, unchecked_td


class VecGymEnv(EnvBase):
    """``num_envs`` gymnasium envs (a SAME_STEP ``SyncVectorEnv``) stepped as one batch.

    ``info_specs``: the info entries to read, name → dtype (e.g. ``{"life_lost": torch.bool}``)."""

    def __init__(self, vec: gym.vector.VectorEnv, info_specs: dict[str, torch.dtype] | None = None):
        if vec.metadata.get("autoreset_mode") != gym.vector.AutoresetMode.SAME_STEP:
            raise ValueError("VecGymEnv needs a vector env with autoreset_mode=AutoresetMode.SAME_STEP")
        n = vec.num_envs
        super().__init__(batch_size=torch.Size([n]), device="cpu")
        self._env = vec
        self._info = dict(info_specs or {})
        obs = gym_space_to_spec(vec.single_observation_space, device="cpu")
        act = gym_space_to_spec(vec.single_action_space, device="cpu")
        self.observation_spec = Composite(
            observation=obs.expand(n, *obs.shape),
            **{k: Unbounded(shape=(n,), dtype=dtype) for k, dtype in self._info.items()}, shape=(n,))
        self.action_spec = act.expand(n, *act.shape)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32)
        self.done_spec = Composite(**{k: Categorical(2, shape=(n, 1), dtype=torch.bool)
                                      for k in ("done", "terminated", "truncated")}, shape=(n,))
        self._one_hot = isinstance(vec.single_action_space, gym.spaces.Discrete)  # a OneHot action spec
        self._obs_dtype = obs.dtype
        self._next_obs = None  # what a partial reset after the last step returns (new episodes' first obs)

    # --- gymnasium ↔ tensors ---------------------------------------------------------------------------
    def _obs(self, obs: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(obs).to(self._obs_dtype)

    def _read_info(self, out: dict, info: dict) -> None:
        for k, dtype in self._info.items():
            out[k] = torch.as_tensor(info[k]).to(dtype)

    def _gym_action(self, action: torch.Tensor) -> np.ndarray:
        return (action.argmax(-1) if self._one_hot else action).detach().numpy()

    def step_transition(self, action: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """One step on tensors: (s_{t+1}, r [N, 1] float32, terminated [N, 1], truncated [N, 1], info), s_{t+1} of
        a done env being its episode's last observation, as ``_step`` gives them (``obs_after_reset`` gives what
        the partial reset after it gives)."""
        obs, reward, terminated, truncated, info = self._env.step(self._gym_action(action))
        done = terminated | truncated
        self._next_obs = self._obs(obs)
        next_obs = self._next_obs
        if done.any():  # the step's observation of a done env is its next episode's first one
            next_obs = next_obs.clone()
            idx = done.nonzero()[0]
            next_obs[idx] = self._obs(np.stack(info["final_obs"][idx]))
        return (next_obs, torch.as_tensor(reward, dtype=torch.float32).unsqueeze(-1),
                torch.as_tensor(terminated).unsqueeze(-1), torch.as_tensor(truncated).unsqueeze(-1), info)

    def obs_after_reset(self, reset: torch.Tensor) -> torch.Tensor:
        """The observations ``_reset`` gives after the last step when the envs flagged in ``reset`` [N] are reset:
        gymnasium reset the done envs inside the step; when every env is reset it resets them all again."""
        if self._next_obs is not None and not reset.all():
            return self._next_obs
        obs, _ = self._env.reset()
        self._next_obs = None
        return self._obs(obs)

    def _step(self, tensordict):
        next_obs, reward, terminated, truncated, info = self.step_transition(tensordict.get("action"))
        out = {"observation": next_obs, "reward": reward, "done": terminated | truncated,
               "terminated": terminated, "truncated": truncated}
        self._read_info(out, info)
        return unchecked_td(out, self.batch_size)

    def _reset(self, tensordict=None, **kwargs):
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is not None and self._next_obs is not None and not reset.all():
            # the done envs were reset by gymnasium inside the last step; every env's current observation is
            # the last step's (the reset ones: their first)
            obs, info = self.obs_after_reset(reset.reshape(-1)), None
        else:
            obs, info = self._env.reset()
            obs = self._obs(obs)
            self._next_obs = None
        out = {"observation": obs}
        false = torch.zeros(self.batch_size + (1,), dtype=torch.bool)
        out.update(done=false, terminated=false.clone(), truncated=false.clone())
        if self._info:
            if info is None:
                out.update({k: torch.zeros(self.batch_size, dtype=d) for k, d in self._info.items()})
            else:
                self._read_info(out, info)
        return unchecked_td(out, self.batch_size)

    def _set_seed(self, seed: int | None) -> None:
        # as GymWrapper does with gymnasium: seeding is a reset with the seed (envs get seed, seed + 1, ...);
        # later full resets continue the envs' seeded RNGs
        self._env.reset(seed=seed)
        self._next_obs = None

    @property
    def vector_env(self) -> gym.vector.VectorEnv:
        """The gymnasium vector env it steps."""
        return self._env

    @property
    def info_keys(self) -> tuple[str, ...]:
        """The info entries each step reports (e.g. Atari's life_lost)."""
        return tuple(self._info)

    def forget_last_step(self) -> None:
        """The next reset is a full one (the last step's new episodes are not taken up)."""
        self._next_obs = None

    def close(self, *, raise_if_closed: bool = True) -> None:
        self._env.close()
        super().close(raise_if_closed=raise_if_closed)
