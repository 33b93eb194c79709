"""Ornstein-Uhlenbeck exploration noise with a scale annealed over the exploration episodes.

MADDPG explores with OU noise (thesis Sec. 3.2.2). As in Table 5.3/5.4 the noise scale falls linearly
from ``init_scale`` to ``final_scale`` over ``exploration_episodes`` and stays at ``final_scale`` after.
"""

import numpy as np


def annealed_scale(episode: int, exploration_episodes: int, init_scale: float, final_scale: float) -> float:
    """Noise scale at training episode ``episode`` (0-based)."""
    remaining = max(0.0, 1.0 - episode / max(exploration_episodes, 1))
    return final_scale + (init_scale - final_scale) * remaining


class OUNoise:
    """Independent OU processes of shape ``shape``: dx = theta (mu - x) + sigma N(0, 1), per step."""

    def __init__(
        self, shape: tuple[int, ...], theta: float, sigma: float, rng: np.random.Generator, mu: float = 0.0
    ) -> None:
        self.shape = shape
        self.theta = theta
        self.sigma = sigma
        self.mu = mu
        self.rng = rng
        self.state = np.full(shape, mu)

    def reset(self) -> None:
        self.state = np.full(self.shape, self.mu)

    def sample(self) -> np.ndarray:
        self.state = (
            self.state
            + self.theta * (self.mu - self.state)
            + self.sigma * self.rng.standard_normal(self.shape)
        )
        return self.state.copy()
