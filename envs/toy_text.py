"""Gymnasium toy-text environments as finite MDPs, and model-free episodes for those without a model.

``FrozenLake-v1``, ``CliffWalking-v1`` and ``Taxi-v4`` expose their model as
``env.unwrapped.P[s][a] = [(p, s', r, terminated), ...]``; :func:`mdp_from_gymnasium` turns it into a
:class:`~envs.finite_mdp.FiniteMDP`, so DP and every sampling method run on them. ``Blackjack-v1`` has
no model: :class:`GymEpisodes` samples its episodes from gymnasium itself, for the Monte Carlo recipes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from envs.finite_mdp import Episodes, FiniteMDP


def mdp_from_gymnasium(env_id: str, **kwargs) -> FiniteMDP:
    """The model of a toy-text environment as a FiniteMDP; state names are the integers as strings."""
    env = gym.make(env_id, **kwargs)
    core = env.unwrapped
    S, A = int(env.observation_space.n), int(env.action_space.n)
    P = torch.zeros(S, A, S, dtype=torch.float64)
    reward = torch.zeros(S, A, S, dtype=torch.float64)
    done_into = torch.zeros(S, dtype=torch.bool)
    for s in range(S):
        for a in range(A):
            for p, s_next, r, terminated in core.P[s][a]:
                P[s, a, s_next] += p
                reward[s, a, s_next] += p * r
                done_into[s_next] |= bool(terminated) and p > 0
    reward = torch.where(P > 0, reward / P.clamp(min=1e-300), reward)
    # A state is terminal if some transition ends the episode on entering it; from the live states
    # reachable from the start the flag must agree, or termination is not a function of the next state.
    initial = torch.as_tensor(np.asarray(core.initial_state_distrib, dtype=np.float64))
    frontier, seen = [int(s) for s in (initial > 0).nonzero().flatten()], set()
    while frontier:
        s = frontier.pop()
        if s in seen or done_into[s]:
            continue
        seen.add(s)
        for a in range(A):
            for p, s_next, _, terminated in core.P[s][a]:
                if p > 0 and bool(terminated) != bool(done_into[s_next]):
                    raise ValueError(f"{env_id}: termination depends on more than the next state")
                frontier.append(int(s_next))
    terminal = done_into
    legal = torch.ones(S, A, dtype=torch.bool)
    legal[terminal] = False
    P[terminal] = 0.0
    env.close()
    return FiniteMDP(env_id, [str(s) for s in range(S)], action_names(env_id, A), P, reward,
                     torch.zeros(S, A, dtype=torch.float64), legal, terminal, initial)


_ACTION_NAMES = {
    "FrozenLake": ["left", "down", "right", "up"],
    "CliffWalking": ["up", "right", "down", "left"],
    "Taxi": ["south", "north", "east", "west", "pickup", "dropoff"],
    "Blackjack": ["stick", "hit"],
}


def action_names(env_id: str, num_actions: int) -> list[str]:
    """Gymnasium's action meanings for the toy-text families, else the indices as strings."""
    names = _ACTION_NAMES.get(env_id.split("-")[0])
    return list(names) if names and len(names) == num_actions else [str(a) for a in range(num_actions)]


def has_model(env_id: str, **kwargs) -> bool:
    env = gym.make(env_id, **kwargs)
    try:
        return hasattr(env.unwrapped, "P")
    finally:
        env.close()


class GymEpisodes:
    """Episodes of a gymnasium environment with (tuples of) discrete observations and discrete actions.

    Observations are flattened to one state index (mixed radix over the tuple); names are
    ``"12,10,0"`` for the tuple (12, 10, 0). Every action is legal in every state.
    """

    def __init__(self, env_id: str, n_envs: int, seed: int, **kwargs):
        self.name = env_id
        self.envs = [gym.make(env_id, **kwargs) for _ in range(n_envs)]
        space = self.envs[0].observation_space
        spaces = space.spaces if isinstance(space, gym.spaces.Tuple) else (space,)
        if not all(isinstance(s, gym.spaces.Discrete) for s in spaces) or not isinstance(
            self.envs[0].action_space, gym.spaces.Discrete
        ):
            raise ValueError(f"{env_id}: needs discrete (or tuple-of-discrete) observations and discrete actions")
        self.radix = [int(s.n) for s in spaces]
        self.offset = [int(s.start) for s in spaces]
        S = int(np.prod(self.radix))
        A = int(self.envs[0].action_space.n)
        self.state_names = [",".join(str(int(v)) for v in self._unflatten(i)) for i in range(S)]
        self.action_names = action_names(env_id, A)
        self.legal = torch.ones(S, A, dtype=torch.bool)
        self.terminal = torch.zeros(S, dtype=torch.bool)
        self._seeds = iter(np.random.SeedSequence(seed).generate_state(n_envs).tolist())
        self._seeded = False

    @property
    def num_states(self) -> int:
        return len(self.state_names)

    @property
    def num_actions(self) -> int:
        return len(self.action_names)

    def random_policy(self) -> torch.Tensor:
        return torch.full((self.num_states, self.num_actions), 1.0 / self.num_actions, dtype=torch.float64)

    def _flatten(self, obs) -> int:
        obs = obs if isinstance(obs, tuple) else (obs,)
        i = 0
        for v, n, o in zip(obs, self.radix, self.offset):
            i = i * n + (int(v) - o)
        return i

    def _unflatten(self, i: int) -> list[int]:
        out = []
        for n, o in zip(reversed(self.radix), reversed(self.offset)):
            out.append(i % n + o)
            i //= n
        return out[::-1]

    def episodes(self, act, n: int, max_steps: int, generator: torch.Generator | None = None) -> Episodes:
        """n episodes, one per environment; ``act(s: Tensor[n]) -> Tensor[n]`` picks the actions."""
        assert n == len(self.envs)
        if not self._seeded:
            obs = [env.reset(seed=next(self._seeds))[0] for env in self.envs]
            self._seeded = True
        else:
            obs = [env.reset()[0] for env in self.envs]
        s = torch.tensor([self._flatten(o) for o in obs])
        alive = torch.ones(n, dtype=torch.bool)
        cols = []
        for _ in range(max_steps):
            a = act(s)
            r = torch.zeros(n, dtype=torch.float64)
            s_next, mask_t = s.clone(), alive.clone()
            for i in alive.nonzero().flatten().tolist():
                o, rew, term, trunc, _ = self.envs[i].step(int(a[i]))
                s_next[i], r[i] = self._flatten(o), rew
                alive[i] = not (term or trunc)
            cols.append((s, a, r, mask_t))
            s = s_next
            if not alive.any():
                break
        states, actions, rewards, mask = (torch.stack(c, 1) for c in zip(*cols))
        return Episodes(states, actions, rewards, mask)
