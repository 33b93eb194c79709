"""The safety layer of Dalal et al. 2018 ("Safe Exploration in Continuous Action Spaces") as used by
thesis Algorithm 1, lines 1-17 (phase 1, learning) and 23-24 (phase 2, correcting actions).

Constraints: for agent i, one per other agent j, c_ij = min_separation - |p_j - p_i| (safe when
<= 0), from :func:`uavnav.contract.separation_constraints` via the world's ``constraint_values()``.

Phase 1 drives the world with random actions and records (o, a, c, c_next). Per agent a network
g_i(o_i; w_i) outputs one sensitivity vector per constraint, trained by least squares so that
c_next ~ c + g(o)^T a (Algorithm 1 line 13). With ``learn_drift`` the same network also outputs a
drift term h(o), c_next ~ c + h(o) + g(o)^T a: a world whose agents have momentum changes the
separation even when a = 0, which the thesis's model cannot represent (h = 0 is the thesis's form).

Each g_i reads agent i's own observation o_i (Algorithm 1 line 11), or with
``SafetyInputs.ALL_OBSERVATIONS`` the joint observation (every agent's o_j, i.e. the state s of
Dalal et al.'s g(s; w) and thesis Sec. 3.3). The joint input sees the other agents' velocities, which
drive most of a separation's change in a world with momentum; o_i alone cannot predict it.

Phase 2 replaces each agent's action a by the least-norm a* with c + h + g^T a* <= -margin for every
constraint and |a*| <= 1, solved exactly by :func:`uavnav.marl.projection.least_norm_correction`
(closed form for one active constraint, small exact QP for several, soft slack when infeasible).
"""

import enum
from typing import Any, NamedTuple

import numpy as np
import torch

from uavnav.envs.base import MultiAgentEnv
from uavnav.marl.networks import Activation, AgentMLPs
from uavnav.marl.projection import least_norm_correction


class SafetyInputs(enum.Enum):
    """What g_i(.; w_i) reads."""

    OWN_OBSERVATION = "own_observation"  # o_i, thesis Algorithm 1
    ALL_OBSERVATIONS = "all_observations"  # (o_1, ..., o_N), the full state as in Dalal et al.


class SafetyCorrection(NamedTuple):
    actions: np.ndarray  # (..., N, 2) corrected actions
    intervened: np.ndarray  # (..., N) bool, the layer changed the action
    infeasible: np.ndarray  # (..., N) bool, no action satisfied every constraint; soft fallback used


class SafetyDataset(NamedTuple):
    obs: np.ndarray  # (M, N, obs_dim)
    actions: np.ndarray  # (M, N, 2)
    constraints: np.ndarray  # (M, N, N - 1)
    next_constraints: np.ndarray  # (M, N, N - 1)


class SafetyLayer:
    """g_i(o_i; w_i) for every agent i, and the action correction that uses it."""

    def __init__(
        self,
        num_agents: int,
        obs_dim: int,
        action_dim: int,
        hidden: tuple[int, ...],
        inputs: SafetyInputs,
        learn_drift: bool,
        margin: float,
        slack_penalty: float,
        seed: int,
    ) -> None:
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.hidden = hidden
        self.inputs = inputs
        self.learn_drift = learn_drift
        self.margin = margin
        self.slack_penalty = slack_penalty
        self.num_constraints = num_agents - 1
        outputs = self.num_constraints * (action_dim + 1)
        generator = torch.Generator().manual_seed(seed)
        in_dim = obs_dim if inputs is SafetyInputs.OWN_OBSERVATION else num_agents * obs_dim
        self.model = AgentMLPs(num_agents, in_dim, hidden, outputs, Activation.RELU, generator)

    def sensitivities(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """g (..., N, N-1, action_dim) and drift h (..., N, N-1) (zeros unless ``learn_drift``)."""
        if self.inputs is SafetyInputs.ALL_OBSERVATIONS:
            joint = obs.flatten(-2).unsqueeze(-2)
            obs = joint.expand(*joint.shape[:-2], self.num_agents, joint.shape[-1])
        out = self.model(obs).unflatten(-1, (self.num_constraints, self.action_dim + 1))
        drift = out[..., -1] if self.learn_drift else torch.zeros_like(out[..., -1])
        return out[..., :-1], drift

    def predict_next(
        self, obs: torch.Tensor, constraints: torch.Tensor, actions: torch.Tensor
    ) -> torch.Tensor:
        """c_next predicted = c + h(o) + g(o)^T a, shape (..., N, N-1)."""
        g, drift = self.sensitivities(obs)
        return constraints + drift + torch.einsum("...nkd,...nd->...nk", g, actions)

    @torch.no_grad()
    def correct(self, obs: np.ndarray, constraints: np.ndarray, actions: np.ndarray) -> SafetyCorrection:
        """The least-norm safe actions for observations (..., N, obs_dim), constraints (..., N, N-1)."""
        lead = actions.shape[:-1]
        g, drift = self.sensitivities(torch.as_tensor(obs, dtype=torch.float32))
        bounds = -(constraints + drift.numpy() + self.margin)
        k, d = self.num_constraints, self.action_dim
        result = least_norm_correction(
            actions.reshape(-1, d), g.numpy().reshape(-1, k, d), bounds.reshape(-1, k), self.slack_penalty
        )
        return SafetyCorrection(
            result.actions.reshape(*lead, d).astype(np.float32),
            result.changed.reshape(lead),
            result.infeasible.reshape(lead),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the checkpoint format."""
        return {
            "num_agents": self.num_agents,
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "hidden": list(self.hidden),
            "inputs": self.inputs.value,
            "learn_drift": self.learn_drift,
            "margin": self.margin,
            "slack_penalty": self.slack_penalty,
            "model": self.model.state_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SafetyLayer":
        layer = cls(
            data["num_agents"],
            data["obs_dim"],
            data["action_dim"],
            tuple(data["hidden"]),
            SafetyInputs(data["inputs"]),
            data["learn_drift"],
            data["margin"],
            data["slack_penalty"],
            seed=0,
        )
        layer.model.load_state_dict(data["model"])
        return layer


def collect_random_walks(env: MultiAgentEnv, episodes: int, seed: int) -> SafetyDataset:
    """Algorithm 1 lines 2-8: drive ``env`` with uniform random actions for at least ``episodes`` episodes."""
    rng = np.random.default_rng(seed)
    rows: list[tuple[np.ndarray, ...]] = []
    rounds = -(-episodes // env.num_worlds)
    for round_index in range(rounds):
        obs = env.reset(seed=seed + round_index)
        for _ in range(env.episode_length):
            constraints = env.constraint_values()
            actions = rng.uniform(-1.0, 1.0, size=(env.num_worlds, env.num_agents, 2)).astype(np.float32)
            result = env.step(actions)
            rows.append((obs, actions, constraints, env.constraint_values()))
            obs = result.obs
    return SafetyDataset(*(np.concatenate(column).astype(np.float32) for column in zip(*rows, strict=True)))


def fit_safety_layer(
    layer: SafetyLayer, data: SafetyDataset, updates: int, batch_size: int, lr: float, seed: int
) -> float:
    """Algorithm 1 lines 9-16: minimise ||c_next - (c + h + g^T a)||^2; returns the final-epoch MSE."""
    rng = np.random.default_rng(seed)
    optimizer = torch.optim.Adam(layer.model.parameters(), lr=lr)
    tensors = [torch.as_tensor(column) for column in data]
    losses = []
    for _ in range(updates):
        rows = torch.as_tensor(rng.integers(0, len(data.obs), size=batch_size))
        obs, actions, constraints, next_constraints = (t[rows] for t in tensors)
        loss = (layer.predict_next(obs, constraints, actions) - next_constraints).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    tail = losses[-max(1, updates // 10) :]
    return float(np.mean(tail))
