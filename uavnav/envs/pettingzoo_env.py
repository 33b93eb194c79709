"""Any single-world :class:`~uavnav.envs.base.MultiAgentEnv` as a PettingZoo ``ParallelEnv``.

Agents are named ``uav_0`` .. ``uav_{N-1}``. Episodes end by the time limit only, so every agent is
*truncated* (never terminated) after ``episode_length`` steps and ``agents`` becomes empty.
Episode seeds come from a ``numpy.random.Generator``: ``reset(seed=s)`` reseeds it with ``s`` and
starts an episode from its first draw, ``reset()`` starts one from its next draw, so a run is
reproducible from its first seed.
"""

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from uavnav.envs.base import MultiAgentEnv

AgentId = str


class PettingZooParallelEnv(ParallelEnv[AgentId, np.ndarray, np.ndarray]):
    """Wraps ``env`` (``num_worlds == 1``); ``seed`` seeds the episodes until a ``reset(seed=...)``."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "name": "uavnav_parallel_v0"}

    def __init__(self, env: MultiAgentEnv, seed: int = 0) -> None:
        if env.num_worlds != 1:
            raise ValueError(f"PettingZooParallelEnv needs num_worlds == 1, got {env.num_worlds}")
        self.env = env
        self.possible_agents = [f"uav_{i}" for i in range(env.num_agents)]
        self.agents: list[AgentId] = []
        self.render_mode = None
        self._seeds = np.random.default_rng(seed)
        # PettingZoo wants the same space object on every call for an agent.
        obs_dim, action_dim = env.spec.obs_dim, env.spec.action_dim
        self._observation_spaces = {
            agent: spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32)
            for agent in self.possible_agents
        }
        self._action_spaces = {
            agent: spaces.Box(-1.0, 1.0, shape=(action_dim,), dtype=np.float32)
            for agent in self.possible_agents
        }

    def observation_space(self, agent: AgentId) -> spaces.Box:
        return self._observation_spaces[self._known(agent)]

    def action_space(self, agent: AgentId) -> spaces.Box:
        return self._action_spaces[self._known(agent)]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[AgentId, np.ndarray], dict[AgentId, dict[str, Any]]]:
        if seed is not None:
            self._seeds = np.random.default_rng(seed)
        obs = self.env.reset(int(self._seeds.integers(2**63)))
        self.agents = list(self.possible_agents)
        return self._per_agent(obs[0]), {agent: {} for agent in self.agents}

    def step(
        self, actions: dict[AgentId, np.ndarray]
    ) -> tuple[
        dict[AgentId, np.ndarray],
        dict[AgentId, float],
        dict[AgentId, bool],
        dict[AgentId, bool],
        dict[AgentId, dict[str, Any]],
    ]:
        if not self.agents:
            raise RuntimeError("step() with no live agents; call reset()")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"no action for {missing[0]}; every live agent needs one")
        joint = np.stack([np.asarray(actions[agent], dtype=np.float64) for agent in self.possible_agents])
        result = self.env.step(joint[None])
        truncated = bool(result.dones[0])
        world_info = {
            "collisions": int(result.collisions[0]),
            "min_separation": float(result.min_separation[0]),
        }
        obs = self._per_agent(result.obs[0])
        rewards = {agent: float(result.rewards[0, i]) for i, agent in enumerate(self.possible_agents)}
        terminations = dict.fromkeys(self.possible_agents, False)
        truncations = dict.fromkeys(self.possible_agents, truncated)
        infos = {
            agent: {"reached": bool(result.reached[0, i]), **world_info}
            for i, agent in enumerate(self.possible_agents)
        }
        if truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _per_agent(self, obs: np.ndarray) -> dict[AgentId, np.ndarray]:
        return {agent: obs[i] for i, agent in enumerate(self.possible_agents)}

    def _known(self, agent: AgentId) -> AgentId:
        if agent not in self._action_spaces:
            raise KeyError(f"no agent {agent!r}; agents are {self.possible_agents}")
        return agent
