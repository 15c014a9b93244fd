"""Environment names to environments: the book's MDPs, gymnasium toy-text models, model-free gymnasium ids."""

from __future__ import annotations

import ast

import gymnasium as gym

from envs.book_mdps import BOOK_MDPS
from envs.finite_mdp import FiniteMDP
from envs.toy_text import GymEpisodes, has_model, mdp_from_gymnasium
from envs.errors import ConfigError

TOY_TEXT = ("FrozenLake-v1", "CliffWalking-v1", "Taxi-v4", "Blackjack-v1")
ALLOWED = f"one of {', '.join(BOOK_MDPS)}, or a gymnasium toy-text id ({', '.join(TOY_TEXT)})"


def parse_env_kwargs(pairs: tuple[str, ...] | list[str]) -> dict:
    """``("map_name=8x8", "is_slippery=false")`` -> ``{"map_name": "8x8", "is_slippery": False}``."""
    out = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise ConfigError("env_kwargs", pair, "each item must be key=value, e.g. map_name=8x8")
        low = raw.lower()
        if low in ("true", "false"):
            out[key] = low == "true"
            continue
        try:
            out[key] = ast.literal_eval(raw)
        except Exception:  # not a Python literal (or an odd one, e.g. an unhashable set): keep the string
            out[key] = raw
    return out


def make_finite_env(name: str, env_kwargs: dict | None = None, *, need_model: bool = True, n_envs: int = 1,
                    seed: int = 0):
    """A FiniteMDP for ``name``; with ``need_model=False`` a model-free id gives :class:`GymEpisodes`."""
    env_kwargs = env_kwargs or {}
    if name in BOOK_MDPS:
        if env_kwargs:
            raise ConfigError("env_kwargs", " ".join(f"{k}={v}" for k, v in env_kwargs.items()),
                              f"the book's MDP {name!r} takes no keyword arguments")
        return BOOK_MDPS[name]()
    if name not in gym.registry:
        raise ConfigError("env", name, ALLOWED)
    try:
        model = has_model(name, **env_kwargs)
    except Exception as e:  # gymnasium fails to build it: blame the keyword arguments if there are any
        if env_kwargs:
            raise ConfigError("env_kwargs", " ".join(f"{k}={v}" for k, v in env_kwargs.items()),
                              f"{name} rejected them ({type(e).__name__}: {e})") from None
        raise ConfigError("env", name, f"gymnasium could not make it ({type(e).__name__}: {e}); {ALLOWED}") from None
    if model:
        return mdp_from_gymnasium(name, **env_kwargs)
    if need_model:
        raise ConfigError("env", name, "this recipe needs the environment's model (P); "
                          "model-free environments work with mc_policy_evaluation and mc_control")
    try:
        return GymEpisodes(name, n_envs=n_envs, seed=seed, **env_kwargs)
    except ValueError as e:
        raise ConfigError("env", name, str(e)) from None


def check_mdp(mdp: FiniteMDP, option: str = "env", *, mrp: bool | None = None) -> None:
    """Refuses an MRP where an MDP is needed (and the reverse)."""
    if mrp is True and not mdp.is_mrp:
        raise ConfigError(option, mdp.name, "this recipe needs a Markov reward process: service-dog-mrp or student-mrp")
    if mrp is False and mdp.is_mrp:
        raise ConfigError(option, mdp.name,
                          "this recipe needs an MDP with actions, e.g. service-dog, student, FrozenLake-v1")
