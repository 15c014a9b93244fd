"""A TorchRL ``EnvBase`` view of a batch of board games, for code that wants TensorDicts.

    env = BoardEnv("gomoku", num_games=8, size=9, win_length=5)
    td = env.rollout(50)           # random legal moves (rand_action reads the "action_mask" entry)

Keys: "observation" (17, N, N) float from the view of the player to move, "action_mask" (A,) bool, "to_play"
(+1 black, −1 white); "reward" is the mover's (+1 for the winning move, −1 if the move lost, else 0);
"terminated" when the game is over. Search and self-play use the arrays of ``envs.board`` directly; this view
copies them into tensors each step.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from envs.board import make_game


class BoardEnv(EnvBase):
    batch_locked = True

    def __init__(self, game: str = "gomoku", num_games: int = 1, size: int | None = None, **rules):
        super().__init__(batch_size=torch.Size([num_games]))
        self.game_name, self.rules = game, rules
        self.game = make_game(game, num_games, size, **rules)
        N, A, B = self.game.size, self.game.num_actions, num_games
        self.action_spec = Categorical(A, shape=(B,), dtype=torch.int64)
        self.observation_spec = Composite(
            observation=Unbounded((B, 17, N, N), dtype=torch.float32),
            action_mask=Binary(A, shape=(B, A), dtype=torch.bool),
            to_play=Categorical(3, shape=(B,), dtype=torch.int64),  # shifted by +1 in the spec's range: see _obs
            shape=(B,))
        self.reward_spec = Unbounded((B, 1))
        self.done_spec = Composite(done=Binary(1, shape=(B, 1), dtype=torch.bool),
                                   terminated=Binary(1, shape=(B, 1), dtype=torch.bool),
                                   truncated=Binary(1, shape=(B, 1), dtype=torch.bool), shape=(B,))
        self._rng = np.random.default_rng()

    def _obs(self) -> dict:
        g = self.game
        done = torch.as_tensor(g.done).unsqueeze(-1)
        return {"observation": torch.as_tensor(g.observation()), "action_mask": torch.as_tensor(g.legal_mask()),
                "to_play": torch.as_tensor(g.to_play.astype(np.int64) + 1),  # 0 white, 2 black (a Categorical)
                "done": done, "terminated": done.clone(), "truncated": torch.zeros_like(done)}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        games = np.arange(self.game.num_games)
        if tensordict is not None and "_reset" in tensordict.keys():
            games = np.flatnonzero(tensordict["_reset"].reshape(-1).numpy())
        fresh = make_game(self.game_name, len(games), self.game.size, **self.rules)
        self.game.put(games, fresh)
        return TensorDict(self._obs(), batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict["action"].reshape(-1).numpy()
        reward = self.game.step(actions, where=~self.game.done)
        out = self._obs()
        out["reward"] = torch.as_tensor(reward).unsqueeze(-1)
        return TensorDict(out, batch_size=self.batch_size)

    def rand_action(self, tensordict: TensorDictBase | None = None):
        """A uniformly random legal action per game (any action once a game is over)."""
        mask = self.game.legal_mask()
        mask[~mask.any(-1)] = True
        a = np.where(mask, self._rng.random(mask.shape), -1).argmax(-1)
        tensordict = TensorDict({}, batch_size=self.batch_size) if tensordict is None else tensordict
        tensordict.set("action", torch.as_tensor(a, dtype=torch.int64))
        return tensordict

    def _set_seed(self, seed: int | None):
        self._rng = np.random.default_rng(seed)
        return seed
