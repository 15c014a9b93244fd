"""A finite MDP as tensors: the model for dynamic programming and a batched TorchRL environment.

One type serves every Part I chapter:

* dynamic programming reads the model: ``P[s, a, s']`` and the expected reward ``R[s, a]``;
* sampling methods (MC, TD) call :meth:`FiniteMDP.step` on a batch of independent copies, so the
  100 runs of a book experiment advance in one call;
* :meth:`FiniteMDP.to_env` wraps the same dynamics as a TorchRL ``EnvBase`` for TorchRL users.

A Markov reward process is an MDP with a single action (named ``next``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase


@dataclass
class Episodes:
    """A batch of n episodes padded to length T: S_t, A_t, R_{t+1} and which steps are real."""

    states: torch.Tensor  # [n, T] int64
    actions: torch.Tensor  # [n, T] int64
    rewards: torch.Tensor  # [n, T] float64, 0 on padding
    mask: torch.Tensor  # [n, T] bool, False on padding


@dataclass
class FiniteMDP:
    """A finite MDP. S states, A actions; all tensors are float64 except the masks."""

    name: str
    state_names: list[str]
    action_names: list[str]
    P: torch.Tensor  # [S, A, S'] transition probabilities p(s'|s, a); rows of illegal actions are 0
    reward: torch.Tensor  # [S, A, S'] mean reward of the transition s -a-> s'
    reward_std: torch.Tensor  # [S, A] std of Gaussian reward noise (casino, max-bias); 0 elsewhere
    legal: torch.Tensor  # [S, A] bool, legal actions per state
    terminal: torch.Tensor  # [S] bool, episode ends on entering these states
    initial: torch.Tensor  # [S] start-state distribution

    def __post_init__(self) -> None:
        S, A = len(self.state_names), len(self.action_names)
        assert self.P.shape == (S, A, S) and self.reward.shape == (S, A, S), "P and reward must be [S, A, S]"
        assert self.legal.shape == (S, A) and self.terminal.shape == (S,) and self.initial.shape == (S,)
        rows = self.P.sum(-1)
        ok = torch.where(self.legal, (rows - 1).abs() < 1e-6, rows == 0)
        assert bool(ok[~self.terminal].all()), f"{self.name}: P[s, a] must sum to 1 for legal actions"
        self._cdf = self.P.cumsum(-1)  # [S, A, S'] for inverse-CDF sampling
        self._noisy = bool((self.reward_std > 0).any())
        starts = (self.initial > 0).nonzero().flatten()
        self._single_start = int(starts[0]) if len(starts) == 1 else None

    # --- sizes and names -------------------------------------------------------------------
    @property
    def num_states(self) -> int:
        return len(self.state_names)

    @property
    def num_actions(self) -> int:
        return len(self.action_names)

    @property
    def R(self) -> torch.Tensor:
        """Expected immediate reward r(s, a) = sum_s' p(s'|s,a) r(s,a,s'), shape [S, A]."""
        return (self.P * self.reward).sum(-1)

    @property
    def is_mrp(self) -> bool:
        return self.num_actions == 1

    def random_policy(self) -> torch.Tensor:
        """The uniform random policy over legal actions, pi[s, a], shape [S, A]."""
        legal = self.legal.double()
        return legal / legal.sum(-1, keepdim=True).clamp(min=1)

    # --- sampling, batched over independent copies -------------------------------------------
    def sample_initial(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """n start states drawn from the initial distribution, shape [n]."""
        if self._single_start is not None:
            return torch.full((n,), self._single_start, dtype=torch.int64)
        return torch.multinomial(self.initial.float(), n, replacement=True, generator=generator)

    def step(
        self, s: torch.Tensor, a: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One step of every copy: (S_t, A_t) -> (S_{t+1}, R_{t+1}, terminated), each of shape [n].

        An illegal action raises ``ValueError``, as the book's environments do.
        """
        if not bool(self.legal[s, a].all()):
            bad = int((~self.legal[s, a]).nonzero()[0, 0])
            raise ValueError(
                f"illegal action {self.action_names[int(a[bad])]!r} in state {self.state_names[int(s[bad])]!r}"
            )
        cdf = self._cdf[s, a]
        # u·total < total = cdf[-1]: the search lands on a next state of non-zero probability despite round-off
        u = torch.rand(s.shape, generator=generator, dtype=cdf.dtype).unsqueeze(-1) * cdf[..., -1:]
        s_next = torch.searchsorted(cdf, u, right=True).squeeze(-1)
        r = self.reward[s, a, s_next]
        if self._noisy:
            r = r + self.reward_std[s, a] * torch.randn(s.shape, generator=generator, dtype=r.dtype)
        return s_next, r, self.terminal[s_next]

    def episodes(self, act, n: int, max_steps: int, generator: torch.Generator | None = None):
        """n episodes from the start distribution, padded to the longest; ``act(s) -> a`` is batched.

        Episodes still running after ``max_steps`` are cut there (truncated).
        """
        s = self.sample_initial(n, generator)
        s_idle = int(self.initial.argmax())  # finished copies step from here, and the step is masked out
        a_idle = int(self.legal[s_idle].double().argmax())
        alive = torch.ones(n, dtype=torch.bool)
        cols = []
        for _ in range(max_steps):
            a = act(s)
            s_next, r, term = self.step(torch.where(alive, s, s_idle), torch.where(alive, a, a_idle), generator)
            cols.append((s, a, torch.where(alive, r, 0.0), alive.clone()))
            alive &= ~term
            s = torch.where(alive, s_next, s)
            if not alive.any():
                break
        states, actions, rewards, mask = (torch.stack(c, 1) for c in zip(*cols))
        return Episodes(states, actions, rewards, mask)

    def to_env(self, batch_size: int | tuple[int, ...] = (), seed: int = 0) -> "FiniteMDPEnv":
        return FiniteMDPEnv(self, batch_size=batch_size, seed=seed)


class FiniteMDPEnv(EnvBase):
    """The :class:`FiniteMDP` as a TorchRL environment over a batch of independent copies.

    Keys: ``observation`` (state index), ``action_mask`` (legal actions of that state), ``action``
    (action index), ``reward``, ``done``/``terminated``. Wrap it in ``torchrl.envs.ActionMask`` to make
    ``rand_action`` respect the legal actions; an illegal action raises ``ValueError``.
    """

    def __init__(self, mdp: FiniteMDP, batch_size: int | tuple[int, ...] = (), seed: int = 0):
        batch_size = torch.Size([batch_size] if isinstance(batch_size, int) else batch_size)
        super().__init__(batch_size=batch_size)
        self.mdp = mdp
        self._generator = torch.Generator().manual_seed(seed)
        S, A = mdp.num_states, mdp.num_actions
        self.observation_spec = Composite(
            observation=Categorical(S, shape=batch_size, dtype=torch.int64),
            action_mask=Binary(n=A, shape=(*batch_size, A), dtype=torch.bool),
            shape=batch_size,
        )
        self.action_spec = Categorical(A, shape=batch_size, dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(*batch_size, 1), dtype=torch.float64)
        self.state = torch.zeros(batch_size, dtype=torch.int64)

    def _obs(self, s: torch.Tensor) -> TensorDict:
        # A terminal state has no legal action; its mask is all True so that a mask-aware random policy
        # (ActionMask + rand_action) never faces an empty choice. Stepping from it still raises.
        mask = self.mdp.legal[s] | self.mdp.terminal[s].unsqueeze(-1)
        return TensorDict(observation=s.clone(), action_mask=mask, batch_size=self.batch_size)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = max(1, self.batch_size.numel())
        fresh = self.mdp.sample_initial(n, self._generator).reshape(self.batch_size)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(self.batch_size)
            self.state = torch.where(mask, fresh, self.state)
        else:
            self.state = fresh
        td = self._obs(self.state)
        td.set("done", torch.zeros((*self.batch_size, 1), dtype=torch.bool))
        td.set("terminated", torch.zeros((*self.batch_size, 1), dtype=torch.bool))
        return td

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = tensordict["action"].reshape(-1)
        s_next, r, term = self.mdp.step(self.state.reshape(-1), a, self._generator)
        self.state = s_next.reshape(self.batch_size)
        td = self._obs(self.state)
        td.set("reward", r.reshape(*self.batch_size, 1))
        td.set("done", term.reshape(*self.batch_size, 1))
        td.set("terminated", term.reshape(*self.batch_size, 1))
        return td

    def _set_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(0 if seed is None else seed)
