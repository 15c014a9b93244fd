"""DeepSea (bsuite's definition, deterministic form): the exploration task of chapter 13's CPU demonstration.

    env = gym.make("DeepSea-v0", size=16)        # or --env deep-sea --size 16 in the policy-gradient recipes

An N×N grid. The agent starts at the top left (row 0, column 0); each step it goes one row down and one column
left or right (clipped at the walls), so an episode lasts exactly N steps. Which of the two actions means "right"
is drawn per cell, once, from ``mapping_seed`` (the same for every run seed: one fixed task). Each "right" costs
0.01 / N; a "right" taken in the last column (possible only on the last step) gives +1. The optimal return is
1 − 0.01 = 0.99; every other policy's return is ≤ 0, and a policy that is uniform at random finds the reward with
probability 2^−N. The observation is the one-hot grid, flattened to N² floats (after the last step, the cell the
agent stands on in the last row).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

MOVE_COST = 0.01  # bsuite's unscaled_move_cost: the total cost of going right on every step


class DeepSea(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, size: int = 10, mapping_seed: int = 0, render_mode: str | None = None):
        if not isinstance(size, int) or size < 2:
            raise ValueError(f"size must be an integer >= 2, got {size!r}")
        self.size = size
        self.action_mapping = np.random.RandomState(mapping_seed).binomial(1, 0.5, (size, size))  # "right" per cell
        self.observation_space = gym.spaces.Box(0.0, 1.0, (size * size,), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.row = self.column = 0

    def _obs(self, row: int, column: int) -> np.ndarray:
        obs = np.zeros(self.size * self.size, np.float32)
        obs[row * self.size + column] = 1.0
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.row = self.column = 0
        return self._obs(0, 0), {}

    def step(self, action):
        right = int(action) == self.action_mapping[self.row, self.column]
        reward = 1.0 if right and self.column == self.size - 1 else 0.0
        if right:
            self.column = min(self.column + 1, self.size - 1)
            reward -= MOVE_COST / self.size
        else:
            self.column = max(self.column - 1, 0)
        self.row += 1
        done = self.row == self.size
        return self._obs(min(self.row, self.size - 1), self.column), reward, done, False, {}


def optimal_actions(env: DeepSea) -> list[int]:
    """The actions that go right on every step (return 0.99): the mapping read along the diagonal."""
    return [int(env.action_mapping[i, i]) for i in range(env.size)]


gym.register("DeepSea-v0", entry_point=DeepSea, kwargs={"size": 10})
