"""Replay buffers of joint multi-agent transitions: uniform, and proportional prioritized (PER).

One slot holds a joint transition of all N agents, (o, a, r, o'), as MADDPG's centralized critics need
every agent's observation and action (thesis Sec. 3.2.2). Time-limit ends are not stored: the particle
and fleet worlds have no terminal states, so the TD target always bootstraps from o'.
"""

from typing import Any, NamedTuple

import numpy as np
import torch

from uavnav.marl.sumtree import SumTree


class Batch(NamedTuple):
    """A minibatch of S joint transitions; ``weights`` are the importance weights (ones if uniform)."""

    obs: np.ndarray  # (S, N, obs_dim) float32
    actions: np.ndarray  # (S, N, action_dim) float32
    rewards: np.ndarray  # (S, N) float32
    next_obs: np.ndarray  # (S, N, obs_dim) float32
    weights: np.ndarray  # (S,) float32
    indices: np.ndarray  # (S,) int64 slots, for priority updates


class ReplayBuffer:
    """A ring buffer of joint transitions with uniform sampling."""

    def __init__(self, capacity: int, num_agents: int, obs_dim: int, action_dim: int) -> None:
        self.capacity = capacity
        self.obs = np.zeros((capacity, num_agents, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, num_agents, action_dim), dtype=np.float32)
        self.rewards = np.zeros((capacity, num_agents), dtype=np.float32)
        self.next_obs = np.zeros((capacity, num_agents, obs_dim), dtype=np.float32)
        self.cursor = 0
        self.count = 0

    def __len__(self) -> int:
        return self.count

    def add(
        self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray
    ) -> np.ndarray:
        """Store B transitions (leading axis B); returns the slots written."""
        slots = (self.cursor + np.arange(len(obs))) % self.capacity
        self.obs[slots] = obs
        self.actions[slots] = actions
        self.rewards[slots] = rewards
        self.next_obs[slots] = next_obs
        self.cursor = int((self.cursor + len(obs)) % self.capacity)
        self.count = min(self.count + len(obs), self.capacity)
        return slots

    def _batch(self, slots: np.ndarray, weights: np.ndarray) -> Batch:
        return Batch(
            self.obs[slots],
            self.actions[slots],
            self.rewards[slots],
            self.next_obs[slots],
            weights.astype(np.float32),
            slots,
        )

    def sample(self, size: int, rng: np.random.Generator) -> Batch:
        slots = rng.integers(0, self.count, size=size)
        return self._batch(slots, np.ones(size))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Uniform replay ignores TD errors."""

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and numbers of the filled part, loadable with ``weights_only=True``."""
        n = self.count
        return {
            "cursor": self.cursor,
            "count": n,
            "obs": torch.from_numpy(self.obs[:n].copy()),
            "actions": torch.from_numpy(self.actions[:n].copy()),
            "rewards": torch.from_numpy(self.rewards[:n].copy()),
            "next_obs": torch.from_numpy(self.next_obs[:n].copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n = state["count"]
        self.cursor, self.count = state["cursor"], n
        for name in ("obs", "actions", "rewards", "next_obs"):
            getattr(self, name)[:n] = np.asarray(state[name])


class PrioritizedReplayBuffer(ReplayBuffer):
    """Proportional PER (Schaul et al. 2016): P(k) = p_k^alpha / sum p^alpha, p_k = |delta_k| + eps.

    New transitions enter with the largest priority seen so far, so each is replayed at least once.
    Importance weights w_k = (n P(k))^-beta are normalised by the batch maximum; the trainer anneals
    beta to 1 over training (thesis Sec. 3.2.2).
    """

    def __init__(
        self, capacity: int, num_agents: int, obs_dim: int, action_dim: int, alpha: float, epsilon: float
    ) -> None:
        super().__init__(capacity, num_agents, obs_dim, action_dim)
        self.alpha = alpha
        self.epsilon = epsilon
        self.tree = SumTree(capacity)
        self.max_priority = 1.0
        self.beta = 0.4

    def add(
        self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray
    ) -> np.ndarray:
        slots = super().add(obs, actions, rewards, next_obs)
        self.tree.update(slots, np.full(len(slots), self.max_priority**self.alpha))
        return slots

    def sample(self, size: int, rng: np.random.Generator) -> Batch:
        slots = self.tree.sample(size, rng)
        probabilities = self.tree.get(slots) / self.tree.total
        weights = (self.count * probabilities) ** (-self.beta)
        return self._batch(slots, weights / weights.max())

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        priorities = np.abs(td_errors) + self.epsilon
        self.max_priority = max(self.max_priority, float(priorities.max()))
        self.tree.update(indices, priorities**self.alpha)

    def state_dict(self) -> dict[str, Any]:
        n = self.count
        return {
            **super().state_dict(),
            "priorities": torch.from_numpy(self.tree.get(np.arange(n))),
            "max_priority": self.max_priority,
            "beta": self.beta,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.tree.update(np.arange(state["count"]), np.asarray(state["priorities"]))
        self.max_priority = state["max_priority"]
        self.beta = state["beta"]
