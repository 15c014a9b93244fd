"""Gymnasium environments for the deep recipes, as batched TorchRL envs.

    env = make_gym_env("CartPole-v1", num_envs=8, seed=0)                 # batch [8]
    env = make_gym_env("ALE/Pong-v5", num_envs=4, seed=0)                 # the book's Atari preprocessing, training
    env = make_gym_env("ALE/Pong-v5", num_envs=10, seed=1, train=False)   # evaluation form: raw score, whole games

Every env is a gymnasium sync vector env inside one TorchRL env (``envs/vec_gym.VecGymEnv``: GymWrapper's data
with less work per step), so a batch of N envs costs one TorchRL step (TorchRL's bookkeeping is paid per
step, not per env, so batching amortises it). Vector envs reset themselves in the same step; the true final
observation is in ``("next", "observation")``.
Each env's ``("next", "episode_reward")`` sums the raw reward, so Atari reports the game score while
learning from clipped rewards.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import torch
from torchrl.envs import (CatFrames, Compose, DoubleToFloat, RenameTransform, RewardClipping, RewardSum, Transform,
                          TransformedEnv, UnsqueezeTransform)
from torchrl.envs.utils import check_env_specs

import envs.deep_sea  # noqa: F401  (registers DeepSea-v0)
from envs.obs_norm import RunningObsNorm
from envs.errors import ConfigError
from envs.torchrl_private import transform_entry
from envs.vec_gym import VecGymEnv

ATARI_FRAME_SKIP = 4  # one agent step = 4 emulator frames
ATARI_MAX_FRAMES = 108_000  # the book's 30-minute episode limit, in emulator frames


ALIASES = {"deep-sea": "DeepSea-v0"}  # this project's own envs by their short names
SIZED = ("deep-sea", "DeepSea-v0")  # envs that take --size


def gym_id(env_id: str) -> str:
    """The gymnasium id behind a name (``deep-sea`` → ``DeepSea-v0``; others unchanged)."""
    return ALIASES.get(env_id, env_id)


def is_atari(env_id: str) -> bool:
    return env_id.startswith("ALE/") or "NoFrameskip" in env_id


class LifeLoss(gym.Wrapper):
    """Adds ``info["life_lost"]``: a life was lost (or the game ended). Terminal for learning only (book ch 7)."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._lives = info.get("lives", 0)
        info["life_lost"] = False
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        lives = info.get("lives", 0)
        info["life_lost"] = bool(terminated or lives < self._lives)
        self._lives = lives
        return obs, reward, terminated, truncated, info


class RoomsVisited(gym.Wrapper):
    """Montezuma's Revenge: ``info["rooms_visited"]``, the number of distinct rooms of this episode so far (the
    room number is RAM byte 3, as the book reads it)."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._rooms = np.zeros(256, dtype=bool)  # an array, not a set: saved with the env's state at a checkpoint
        return obs, self._visit(info)

    def _visit(self, info: dict) -> dict:
        self._rooms[self.unwrapped.ale.getRAM()[3]] = True
        info["rooms_visited"] = int(self._rooms.sum())
        return info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._visit(info)


def is_montezuma(env_id: str) -> bool:
    return "MontezumaRevenge" in env_id


def atari_env(env_id: str, sticky: float, render: bool, noop_max: int = 30,
              max_frames: int = ATARI_MAX_FRAMES) -> gym.Env:
    """Book preprocessing: 1-30 no-ops at reset, frame skip 4 with a max over the last two frames, 84×84 gray."""
    import ale_py

    gym.register_envs(ale_py)
    env = gym.make(env_id, frameskip=1, repeat_action_probability=sticky, max_num_frames_per_episode=max_frames,
                   render_mode="rgb_array" if render else None)
    env = gym.wrappers.AtariPreprocessing(env, noop_max=noop_max, frame_skip=ATARI_FRAME_SKIP, screen_size=84,
                                          terminal_on_life_loss=False, grayscale_obs=True)
    return RoomsVisited(LifeLoss(env)) if is_montezuma(env_id) else LifeLoss(env)


class ClipAction(Transform):
    """Clips the action to [low, high] per dimension on its way into the env (TorchRL's ClipTransform takes
    scalar bounds only); the tensordict keeps the sampled action, so log π(a|s) stays that of the sample."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        self.register_buffer("low", low)
        self.register_buffer("high", high)

    def clip(self, action: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(action, self.high), self.low)

    def _inv_apply_transform(self, action: torch.Tensor) -> torch.Tensor:  # (TorchRL's extension point)
        return self.clip(action)


def check_env_id(env_id: str, **env_kwargs) -> gym.Env:
    """Makes one env to inspect its spaces; an unknown id is a ConfigError naming the option."""
    try:
        if is_atari(env_id):
            return atari_env(env_id, 0.0, False)
        return gym.make(gym_id(env_id), **env_kwargs)
    except (gym.error.Error, ModuleNotFoundError, ImportError) as e:
        raise ConfigError("env", env_id, f"not a gymnasium environment here ({type(e).__name__}: {e}); "
                          "try CartPole-v1, MountainCar-v0, Acrobot-v1, LunarLander-v3, deep-sea, ALE/Pong-v5, "
                          "ALE/Breakout-v5") from None


def action_space(env_id: str) -> gym.Space:
    """The env's action space (an unknown id is a ConfigError naming --env)."""
    probe = check_env_id(env_id)
    space = probe.action_space
    probe.close()
    return space


def is_mujoco(env_id: str) -> bool:
    spec = gym.spec(env_id) if env_id in gym.registry else None
    return spec is not None and "mujoco" in str(spec.entry_point)


def env_family(env_id: str) -> str:
    """What the presets key on: "Atari", "MuJoCo" or "classic control" (any other gymnasium env)."""
    return "Atari" if is_atari(env_id) else "MuJoCo" if is_mujoco(env_id) else "classic control"


def require_discrete(env_id: str, recipe: str) -> int:
    """Number of actions, or a ConfigError if the action space is not Discrete (e.g. DQN on Pendulum-v1)."""
    space = action_space(env_id)
    if not isinstance(space, gym.spaces.Discrete):
        raise ConfigError("env", env_id, f"{recipe} needs a discrete action space (one Q-value per action); "
                          f"{env_id} has {space}. Use a discrete env such as CartPole-v1 or ALE/Pong-v5")
    return int(space.n)


def make_gym_env(env_id: str, *, num_envs: int, seed: int, train: bool = True, sticky_actions: float = 0.0,
             render: bool = False, obs_norm: bool = False, env_kwargs: dict | None = None, noop_max: int = 30,
             max_episode_frames: int = ATARI_MAX_FRAMES) -> TransformedEnv:
    """A batch of ``num_envs`` envs with ``episode_reward``; Atari gets the book's pipeline.

    Atari, ``train=True``: rewards clipped to ±1 for learning, ``life_lost`` as the learning terminal.
    ``train=False`` (evaluation): raw rewards, whole games. ``render`` keeps rgb frames for video.
    ``obs_norm`` (book ch 10): observations normalised by running statistics, then clipped to ±10; the training
    env updates the statistics, an evaluation env (``train=False``) uses the training env's, frozen
    (``sync_obs_norm``). Continuous actions are clipped to the action space on their way into the env only, so
    the policy's log-probabilities stay those of the actions it sampled. ``env_kwargs`` go to ``gym.make``
    (e.g. DeepSea's ``size``). Atari: ``noop_max`` random no-ops at reset, episodes cut at ``max_episode_frames``
    emulator frames; Montezuma's Revenge also reports ``rooms_visited``.
    """
    atari = is_atari(env_id)
    make_one = (lambda: atari_env(env_id, sticky_actions, render, noop_max, max_episode_frames)) if atari else (
        lambda: gym.make(gym_id(env_id), render_mode="rgb_array" if render else None, **(env_kwargs or {})))
    vec = gym.vector.SyncVectorEnv([make_one] * num_envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    info = {}
    if atari:
        info["life_lost"] = torch.bool
        if is_montezuma(env_id):
            info["rooms_visited"] = torch.int64
    base = VecGymEnv(vec, info_specs=info)
    # TorchRL's spec check on a reset and a random step, as GymWrapper made while it was built: it catches specs
    # that do not match the data, and its random draws keep every seed's run what it was with GymWrapper
    base.reset()
    base.rand_step()
    base.reset()
    check_env_specs(base)
    env = TransformedEnv(base, Compose(*env_transforms(base, atari=atari, train=train, obs_norm=obs_norm)))
    env.set_seed(seed)
    return env


def env_transforms(base, *, atari: bool, train: bool = True, obs_norm: bool = False) -> list:
    """make_gym_env's transforms on top of a batched gymnasium env ``base`` (see make_gym_env)."""
    transforms = [RewardSum(in_keys=["reward"], out_keys=["episode_reward"])]  # raw return, before any clipping
    if atari:
        transforms += [
            RenameTransform(["observation"], ["pixels"], create_copy=False),
            UnsqueezeTransform(dim=-3, in_keys=["pixels"]),  # [84, 84] → [1, 84, 84]
            UnsqueezeTransform(dim=-1, in_keys=["life_lost"]),  # [N] → [N, 1], like terminated
            CatFrames(N=4, dim=-3, in_keys=["pixels"]),  # s_t = the last 4 frames (repeated at reset)
        ]
        if train:
            transforms.append(RewardClipping(-1.0, 1.0))
    else:
        if base.observation_spec["observation"].dtype == torch.float64:
            transforms.append(DoubleToFloat())  # MuJoCo observations are float64
        if obs_norm:  # the eval env's copy is frozen; sync_obs_norm gives it the training statistics
            dim = int(base.observation_spec["observation"].shape[-1])
            transforms.append(RunningObsNorm(dim, clip=10.0, frozen=not train))
    space = base.action_spec.space
    if hasattr(space, "low"):  # Box actions: clip what the env receives, keep what the policy sampled
        transforms.append(ClipAction(space.low[0].clone(), space.high[0].clone()))
    return transforms


def _tensor_transforms(env, *, train: bool):
    """(base VecGymEnv, obs transforms in order, action functions last to first) of a ``make_gym_env`` env whose
    transforms the tensor steps below know, or the reason (a sentence) why not: exactly one RewardSum,
    DoubleToFloat on the observation, RunningObsNorm (frozen and gathering nothing unless ``train``), ClipAction;
    exact types, as a subclass may do more, and no info entries. These are this project's own env and transforms,
    built by make_gym_env."""
    base = getattr(env, "base_env", None)
    if not isinstance(base, VecGymEnv) or not isinstance(env.transform, Compose):
        return "the env was not built by envs.gym_envs.make_gym_env"
    if base.info_keys:
        return f"the env reports info entries ({', '.join(base.info_keys)}), which the tensor step does not carry"
    on_obs, on_action, sums = [], [], 0
    for t in env.transform.transforms:
        if type(t) is RewardSum and list(t.in_keys) == ["reward"] and list(t.out_keys) == ["episode_reward"]:
            sums += 1
        elif type(t) is DoubleToFloat and list(t.in_keys) == ["observation"] and not t.in_keys_inv:
            on_obs.append(t)
        elif type(t) is RunningObsNorm and t.key == "observation" and (train or (t.frozen and t.seen is None)):
            on_obs.append(t)
        elif type(t) is ClipAction:
            on_action.insert(0, t.clip)  # inverse transforms run last to first
        else:
            return f"the env has a transform the tensor step does not know ({type(t).__name__})"
    return (base, on_obs, on_action) if sums == 1 else "the env does not sum its return with one RewardSum"


def tensor_steps_why_not(env, *, train: bool = True) -> str | None:
    """Why ``tensor_transition(env, train=train)`` (and, with train=False, ``tensor_step``) is None; None if not."""
    pieces = _tensor_transforms(env, train=train)
    return pieces if isinstance(pieces, str) else None


def _obs_step(t, obs: torch.Tensor, reset: torch.Tensor | None = None) -> torch.Tensor:
    """Transform ``t``'s ``_step`` on an observation (``reset`` [N] given: its ``_reset`` for those envs)."""
    return transform_entry(t, obs) if type(t) is DoubleToFloat else t.observe(obs, reset)


def tensor_transition(env, *, train: bool = True):
    """``env.step_and_maybe_reset`` on plain tensors for a collector, through the env's own transforms (training
    observation statistics included; ``train=False``: only a frozen RunningObsNorm that gathers nothing); None
    where ``env`` has a transform or an info entry this does not know.

        s_next, r, terminated, truncated, s_carried = transition(action)

    s_next is ``("next", "observation")`` (a done env's: its last one), s_carried what the policy sees next (a done
    env's: its next episode's first observation), r the raw reward. As TorchRL does: every transform's step on
    s_next in order (RunningObsNorm updates its statistics with all N), then, if an env is done, every
    transform's reset on the reset observations (RunningObsNorm updates with the reset envs' only), and the done
    envs take the reset's. ClipAction clips the action the env receives. tests/envs/test_lean_collector.py checks
    the batches against TorchRL's Collector."""
    pieces = _tensor_transforms(env, train=train)
    if isinstance(pieces, str):
        return None
    base, on_obs, on_action = pieces

    def transition(action: torch.Tensor):
        for f in on_action:
            action = f(action)
        s_next, reward, terminated, truncated, _ = base.step_transition(action)
        for t in on_obs:
            s_next = _obs_step(t, s_next)
        done = (terminated | truncated).reshape(-1)
        if not done.any():
            return s_next, reward, terminated, truncated, s_next
        s_reset = base.obs_after_reset(done)
        for t in on_obs:
            s_reset = _obs_step(t, s_reset, reset=done)
        mask = done.reshape(-1, *(1,) * (s_next.ndim - 1))
        return s_next, reward, terminated, truncated, torch.where(mask, s_reset, s_next)
    return transition


def tensor_step(env):
    """``env``'s step on plain tensors, action → (s', r, done), through its own transforms, for an evaluation
    that needs no TensorDict; None where ``env`` has a transform or an info entry this does not know.

    s' is what the policy sees next (a done env's: its next episode's first observation, as after TorchRL's
    partial reset) and r the raw reward (RewardSum's input: the caller sums it). It is ``tensor_transition``'s
    step with observation statistics that only a frozen RunningObsNorm may have: DoubleToFloat's cast and its
    normalisation on the observation, ClipAction's clip on the action (tests/envs/test_tensor_step_eval.py
    checks observations, actions and returns against the TensorDict path)."""
    transition = tensor_transition(env, train=False)
    if transition is None:
        return None

    def step(action: torch.Tensor):
        _, reward, terminated, truncated, s = transition(action)
        return s, reward, terminated | truncated
    return step


def find_transform(env, cls):
    """The first transform of type ``cls`` in a ``make_gym_env`` env, or None."""
    return next((t for t in env.transform.modules() if isinstance(t, cls)), None)


@torch.no_grad()
def sync_obs_norm(train_env, eval_env) -> None:
    """Gives ``eval_env`` the training env's current observation statistics, frozen (no-op without obs_norm)."""
    live, frozen = find_transform(train_env, RunningObsNorm), find_transform(eval_env, RunningObsNorm)
    if live is not None and frozen is not None:
        frozen.load_state_dict(live.state_dict())


def vector_env(env) -> gym.vector.SyncVectorEnv:
    """The gymnasium vector env inside a ``make_gym_env`` env (for rendering frames)."""
    base = env.base_env
    while not isinstance(base, VecGymEnv):
        base = base.base_env
    return base.vector_env


def obs_dim(env) -> int:
    return int(np.prod(env.observation_spec["observation"].shape[1:]))


def forget_last_step(env) -> None:
    """Makes the next ``env.reset()`` a full reset, whatever the last step ended (VecGymEnv.forget_last_step)."""
    base = env.base_env if hasattr(env, "base_env") else env
    if isinstance(base, VecGymEnv):
        base.forget_last_step()


# --- saving the envs' state mid-episode (exact resume without cutting episodes) --------------------------
# Families whose whole state is plain attributes (numbers, arrays, numpy RNGs) of the env and its wrappers, plus
# MuJoCo's qpos/qvel and the emulator state of ALE. Other envs (e.g. Box2D worlds) are restarted at a resume.
_SAVABLE = ("gymnasium.envs.classic_control", "gymnasium.envs.toy_text", "gymnasium.envs.mujoco", "ale_py",
            "envs.deep_sea")
_PLAIN = (int, float, bool, type(None), np.ndarray, np.generic, np.random.Generator)
_MJ_FIELDS = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart")


def _is_plain(v) -> bool:
    if isinstance(v, _PLAIN):
        return True
    if isinstance(v, (tuple, list)):
        return all(_is_plain(x) for x in v)
    return isinstance(v, dict) and all(isinstance(k, str) and _is_plain(x) for k, x in v.items())


def _layers(env: gym.Env):
    while True:
        yield env
        if not isinstance(env, gym.Wrapper):
            return
        env = env.env


def _layer_state(layer) -> dict:
    state = {k: copy.deepcopy(v) for k, v in vars(layer).items() if _is_plain(v)}
    data = getattr(layer, "data", None)
    if type(data).__name__ == "MjData":
        state["__mujoco__"] = {f: getattr(data, f).copy() for f in _MJ_FIELDS} | {"time": data.time}
    if layer is layer.unwrapped and hasattr(layer, "ale"):
        state["__ale__"] = layer.ale.cloneState(include_rng=True)
    return state


def _set_layer_state(layer, state: dict) -> None:
    state = dict(state)
    mj, ale = state.pop("__mujoco__", None), state.pop("__ale__", None)
    for k, v in state.items():
        setattr(layer, k, copy.deepcopy(v))
    if mj is not None:
        import mujoco

        for f in _MJ_FIELDS:
            getattr(layer.data, f)[:] = mj[f]
        layer.data.time = mj["time"]
        mujoco.mj_forward(layer.model, layer.data)
    if ale is not None:
        layer.ale.restoreState(ale)


def get_env_state(env) -> list | None:
    """The state of every gymnasium env inside a ``make_gym_env`` env, mid-episode (RNGs included), or None
    when an env is not of a family known to be saved completely (then a resumed run restarts its episodes)."""
    envs = vector_env(env).envs
    if not all(type(e.unwrapped).__module__.startswith(_SAVABLE) for e in envs):
        return None
    return [[_layer_state(layer) for layer in _layers(e)] for e in envs]


def set_env_state(env, state: list) -> None:
    """Puts back what :func:`get_env_state` saved (into envs built by the same ``make_gym_env`` call)."""
    for e, layers in zip(vector_env(env).envs, state, strict=True):
        for layer, s in zip(_layers(e), layers, strict=True):
            _set_layer_state(layer, s)
