"""What the trainer and the evaluator need from a world: the same interface in 2D and 3D.

A world holds B independent copies (``num_worlds``) of an N-agent episode and steps them together;
the particle world vectorises B with numpy, the fleet world has B = 1 per backend. All arrays have
a leading world axis B, then the agent axis N.
"""

from typing import NamedTuple, Protocol

import numpy as np

from uavnav.contract import ObsActionSpec


class StepResult(NamedTuple):
    """One step of B worlds.

    ``collisions`` counts collision *events* that began this step (a pair counted once per contact);
    ``reached`` is True where an agent is within the reach radius of its own target now;
    ``dones`` is True where the episode ended (time limit); such a world restarts on the next
    :meth:`MultiAgentEnv.reset`, never silently inside :meth:`MultiAgentEnv.step`.
    """

    obs: np.ndarray  # (B, N, obs_dim) float32
    rewards: np.ndarray  # (B, N) float
    dones: np.ndarray  # (B,) bool
    collisions: np.ndarray  # (B,) int
    reached: np.ndarray  # (B, N) bool
    min_separation: np.ndarray  # (B,) float, closest pair this step (world units)
    positions: np.ndarray  # (B, N, D) world positions after the step, D = 2 or 3


class MultiAgentEnv(Protocol):
    @property
    def spec(self) -> ObsActionSpec: ...
    @property
    def num_worlds(self) -> int: ...
    @property
    def num_agents(self) -> int: ...
    @property
    def episode_length(self) -> int:
        """Policy steps in one episode (after any ascent phase)."""
        ...

    @property
    def step_seconds(self) -> float:
        """Time one policy step represents (simulated seconds; the physics dt for the particle world)."""
        ...

    @property
    def targets(self) -> np.ndarray:  # (B, N, D)
        ...

    def reset(self, seed: int) -> np.ndarray:
        """Start new episodes in every world; returns observations (B, N, obs_dim)."""
        ...

    def step(self, actions: np.ndarray) -> StepResult:
        """Apply actions (B, N, 2) in [-1, 1]."""
        ...

    def constraint_values(self) -> np.ndarray:
        """Safety constraints (B, N, N - 1) now: ``min_separation - distance``, safe when <= 0."""
        ...
