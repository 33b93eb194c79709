"""A sum-tree: proportional sampling and priority updates in O(log n), vectorised over a batch.

Leaf k holds the priority p_k of replay slot k; every inner node holds the sum of its two children,
so the root is sum_k p_k. Drawing u ~ U(0, root) and descending left or right by comparing u with the
left child's sum picks slot k with probability p_k / sum p (Schaul et al. 2016, "Prioritized
Experience Replay", Sec. 3.3). Trees are stored heap-style in one array: node 1 is the root, node j
has children 2j and 2j + 1, and the leaves are nodes ``size .. 2 size - 1``.
"""

import numpy as np


class SumTree:
    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.size = 1 << max(0, (capacity - 1).bit_length())  # leaves, a power of two >= capacity
        self.depth = self.size.bit_length() - 1
        self.nodes = np.zeros(2 * self.size)

    @property
    def total(self) -> float:
        return float(self.nodes[1])

    def get(self, indices: np.ndarray) -> np.ndarray:
        return self.nodes[self.size + np.asarray(indices)]

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of slots ``indices``; with repeated slots the last value wins."""
        indices = np.asarray(indices, dtype=np.int64)
        priorities = np.asarray(priorities, dtype=np.float64)
        if np.any(priorities < 0) or not np.all(np.isfinite(priorities)):
            raise ValueError("priorities must be finite and >= 0")
        # keep the last occurrence of each slot
        reversed_unique, first_in_reversed = np.unique(indices[::-1], return_index=True)
        last = len(indices) - 1 - first_in_reversed
        nodes = self.size + reversed_unique
        self.nodes[nodes] = priorities[last]
        for _ in range(self.depth):
            nodes = np.unique(nodes >> 1)
            self.nodes[nodes] = self.nodes[2 * nodes] + self.nodes[2 * nodes + 1]

    def find(self, values: np.ndarray) -> np.ndarray:
        """Slots whose cumulative-priority interval contains each of ``values`` (in [0, total))."""
        values = np.array(values, dtype=np.float64)
        nodes = np.ones(values.shape, dtype=np.int64)
        for _ in range(self.depth):
            left = 2 * nodes
            left_sum = self.nodes[left]
            go_right = (values >= left_sum) & (self.nodes[left + 1] > 0)
            values = np.where(go_right, values - left_sum, values)
            nodes = np.where(go_right, left + 1, left)
        return nodes - self.size

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` slots drawn proportionally to priority, stratified over ``count`` equal segments."""
        if self.total <= 0:
            raise ValueError("cannot sample from a sum-tree whose priorities are all zero")
        bounds = np.linspace(0.0, self.total, count + 1)
        values = rng.uniform(bounds[:-1], bounds[1:])
        return self.find(np.minimum(values, np.nextafter(self.total, 0)))
