"""The safety layer of Dalal et al. 2018 ("Safe Exploration in Continuous Action Spaces") as used by
thesis Algorithm 1, lines 1-17 (phase 1, learning) and 23-24 (phase 2, correcting actions).

Constraints: for agent i, one per other agent j, c_ij = min_separation - |p_j - p_i| (safe when
<= 0), from :func:`uavnav.contract.separation_constraints` via the world's ``constraint_values()``.

Phase 1 drives the world with random-walk actions and records (o, a, c, c_next). Per agent a network
g_i(o_i; w_i) outputs one sensitivity vector per constraint, trained by least squares so that
c_next ~ c + g(o)^T a (Algorithm 1 line 13). Three options extend the thesis's form (all off by
default, all on in the shipped tuned configs), because in a world with momentum most of a
separation's change does not come from the agent's own action:

- ``learn_drift``: the network also outputs a drift h(o), c_next ~ c + h(o) + g(o)^T a;
- ``SafetyInputs.ALL_OBSERVATIONS``: g_i reads the joint observation (the state s of Dalal et al.'s
  g(s; w) and thesis Sec. 3.3), which holds the other agents' velocities; o_i alone does not;
- ``SafetyInputs.PAIR_STATE``: agent i's network is applied to each constraint separately and reads
  only that pair's state (:func:`uavnav.contract.pair_states`: distance, closing and crossing speed,
  the line of sight and both velocities, in the heading frames in the fleet world), all of it taken
  from the joint observation. An MLP on the joint observation has to discover p_j - p_i, v_j - v_i
  and a norm by itself; in the fleet world it predicted the separation 0.4 s ahead of close pairs
  with an RMS error of 0.17 m, the pair state with 0.05 m, as good as constant-velocity
  extrapolation, and it also learns how pitch moves the pair (docs/results-fleet.md);
- ``partner_actions``: the model of pair (i, j) also has the partner's term, c_ij_next ~ c_ij + h_ij +
  g_ij^T a_i + g_ji^T a_j (one separation, seen from both sides); agent i's correction holds the
  partners' proposed actions fixed, so each agent of a closing pair corrects for both.
- ``responsibility`` (with ``partner_actions``; 1 = the above): each agent of a pair removes only
  this share of the pair's predicted violation, the reciprocal split of ORCA (van den Berg et al.
  2011, "Reciprocal n-body collision avoidance"). With 1/2 two agents that both correct meet the
  pair's constraint together instead of each overshooting it; see docs/results-particle.md.
- ``braking_decel`` b (> 0; 0 = off): both phases work on c + max(0, closing)^2 / (2 b) instead of
  c, with the pair's closing speed from :func:`uavnav.contract.pair_states` (m/s and b in m/s^2 in
  the fleet world, arena units/s and units/s^2 in the particle world): a control-barrier-style
  constraint, the pair must be able to stop before the minimum separation if its closing speed
  falls at b (both partners braking: up to twice what one vehicle's pitch limit gives). A separation
  predicted a few steps ahead can still be satisfiable when braking is already too late for a pair
  closing fast under a limited pitch; the braking distance makes that constraint active early.

Phase 1 may also pair c_t with c_{t+k} under an action held for k steps (``horizon``).

Phase 2 replaces each agent's action a by the least-norm a* with c + h + g^T a* <= -margin for every
constraint and |a*| <= 1, solved exactly by :func:`uavnav.marl.projection.least_norm_correction`
(closed form for one active constraint, small exact QP for several, soft slack when infeasible).
"""

import enum
from typing import Any, NamedTuple

import numpy as np
import torch

from uavnav.contract import ObsActionSpec, pair_state_dim, pair_states
from uavnav.envs.base import MultiAgentEnv
from uavnav.marl.networks import Activation, AgentMLPs
from uavnav.marl.projection import least_norm_correction


class SafetyInputs(enum.Enum):
    """What g_i(.; w_i) reads."""

    OWN_OBSERVATION = "own_observation"  # o_i, thesis Algorithm 1
    ALL_OBSERVATIONS = "all_observations"  # (o_1, ..., o_N), the full state as in Dalal et al.
    PAIR_STATE = "pair_state"  # per constraint, that pair's state from (o_1, ..., o_N)


class SafetyCorrection(NamedTuple):
    actions: np.ndarray  # (..., N, 2) corrected actions
    intervened: np.ndarray  # (..., N) bool, the layer changed the action
    infeasible: np.ndarray  # (..., N) bool, no action satisfied every constraint; soft fallback used


class SafetyDataset(NamedTuple):
    obs: np.ndarray  # (M, N, obs_dim)
    actions: np.ndarray  # (M, N, 2)
    constraints: np.ndarray  # (M, N, N - 1)
    next_constraints: np.ndarray  # (M, N, N - 1)
    next_obs: np.ndarray  # (M, N, obs_dim), where next_constraints were measured (for braking_decel)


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
        partner_actions: bool,
        margin: float,
        slack_penalty: float,
        seed: int,
        responsibility: float = 1.0,
        spec: ObsActionSpec | None = None,
        braking_decel: float = 0.0,
    ) -> None:
        """``spec`` (the world's observation spec) is needed by ``SafetyInputs.PAIR_STATE`` and by
        ``braking_decel`` > 0 (the closing speeds come from the pair states)."""
        if inputs is SafetyInputs.PAIR_STATE and spec is None:
            raise ValueError("SafetyInputs.PAIR_STATE needs the observation spec")
        if braking_decel > 0.0 and spec is None:
            raise ValueError(f"braking_decel={braking_decel} needs the observation spec (closing speeds)")
        self.spec = spec
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.hidden = hidden
        self.inputs = inputs
        self.learn_drift = learn_drift
        self.partner_actions = partner_actions
        others = [[j for j in range(num_agents) if j != i] for i in range(num_agents)]
        # constraint k of agent i is the pair (i, j = others[i][k]); in row j that pair is column i'
        self._partner_row = torch.tensor(others, dtype=torch.long).reshape(num_agents, num_agents - 1)
        self._partner_col = torch.tensor(
            [[others[j].index(i) for j in others[i]] for i in range(num_agents)], dtype=torch.long
        ).reshape(num_agents, num_agents - 1)
        self.margin = margin
        self.slack_penalty = slack_penalty
        self.responsibility = responsibility
        self.braking_decel = braking_decel
        self.num_constraints = num_agents - 1
        generator = torch.Generator().manual_seed(seed)
        if inputs is SafetyInputs.PAIR_STATE:
            assert spec is not None
            in_dim, outputs = pair_state_dim(spec), action_dim + 1
        else:
            in_dim = obs_dim if inputs is SafetyInputs.OWN_OBSERVATION else num_agents * obs_dim
            outputs = self.num_constraints * (action_dim + 1)
        self.model = AgentMLPs(num_agents, in_dim, hidden, outputs, Activation.RELU, generator)

    def sensitivities(
        self, obs: torch.Tensor, pairs: np.ndarray | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """g (..., N, N-1, action_dim) and drift h (..., N, N-1) (zeros unless ``learn_drift``);
        ``pairs``: ``pair_states`` of ``obs`` if the caller already has them."""
        if self.inputs is SafetyInputs.PAIR_STATE:
            assert self.spec is not None
            if pairs is None:
                pairs = pair_states(obs.numpy(), self.spec)  # (..., N, K, F)
            pair_input = torch.as_tensor(pairs)
            out = self.model(pair_input.transpose(-2, -3)).transpose(-2, -3)  # each k through agent i's net
        else:
            if self.inputs is SafetyInputs.ALL_OBSERVATIONS:
                joint = obs.flatten(-2).unsqueeze(-2)
                obs = joint.expand(*joint.shape[:-2], self.num_agents, joint.shape[-1])
            out = self.model(obs).unflatten(-1, (self.num_constraints, self.action_dim + 1))
        drift = out[..., -1] if self.learn_drift else torch.zeros_like(out[..., -1])
        return out[..., :-1], drift

    def partner_effect(self, g: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """g_ji^T a_j (..., N, N-1): what the partner j's action does to each pair (i, j)."""
        g_partner = g[..., self._partner_row, self._partner_col, :]
        return torch.einsum("...nkd,...nkd->...nk", g_partner, actions[..., self._partner_row, :])

    def predict_next(
        self, obs: torch.Tensor, constraints: torch.Tensor, actions: torch.Tensor
    ) -> torch.Tensor:
        """c_next predicted = c + h + g_ij^T a_i (+ g_ji^T a_j with ``partner_actions``), (..., N, N-1)."""
        g, drift = self.sensitivities(obs)
        predicted = constraints + drift + torch.einsum("...nkd,...nd->...nk", g, actions)
        if self.partner_actions:
            predicted = predicted + self.partner_effect(g, actions)
        return predicted

    def augment(
        self, obs: np.ndarray, constraints: np.ndarray, pairs: np.ndarray | None = None
    ) -> np.ndarray:
        """The constraints (..., N, N-1) the layer works on: the world's, plus each pair's braking
        distance max(0, closing)^2 / (2 braking_decel) when ``braking_decel`` > 0; ``pairs``:
        ``pair_states`` of ``obs`` if the caller already has them."""
        if self.braking_decel == 0.0:
            return constraints
        assert self.spec is not None
        if pairs is None:
            pairs = pair_states(obs, self.spec)
        closing = np.maximum(0.0, pairs[..., 1].astype(np.float64))
        return (constraints + closing**2 / (2.0 * self.braking_decel)).astype(constraints.dtype)

    @torch.no_grad()
    def correct(self, obs: np.ndarray, constraints: np.ndarray, actions: np.ndarray) -> SafetyCorrection:
        """The least-norm safe actions for observations (..., N, obs_dim), the world's constraints
        (..., N, N-1); with ``braking_decel`` they are augmented here, so callers pass them as measured."""
        lead = actions.shape[:-1]
        obs32 = np.asarray(obs, dtype=np.float32)
        reads_pairs = self.inputs is SafetyInputs.PAIR_STATE or self.braking_decel > 0.0
        pairs = pair_states(obs32, self.spec) if reads_pairs and self.spec is not None else None  # once
        constraints = self.augment(obs32, constraints, pairs)
        g, drift = self.sensitivities(torch.as_tensor(obs32), pairs)
        offset = drift
        if self.partner_actions:  # each agent corrects its own action, the partners' held as proposed
            offset = offset + self.partner_effect(g, torch.as_tensor(actions, dtype=torch.float32))
        bounds = -(constraints + offset.numpy() + self.margin)
        if self.responsibility < 1.0:  # leave the rest of each pair's predicted excess to the partner
            own = torch.einsum("...nkd,...nd->...nk", g, torch.as_tensor(actions, dtype=torch.float32))
            excess = np.maximum(0.0, own.numpy() - bounds)
            bounds = bounds + (1.0 - self.responsibility) * excess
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
            "partner_actions": self.partner_actions,
            "margin": self.margin,
            "slack_penalty": self.slack_penalty,
            "responsibility": self.responsibility,
            "braking_decel": self.braking_decel,
            "spec": None if self.spec is None else self.spec.to_dict(),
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
            data["partner_actions"],
            data["margin"],
            data["slack_penalty"],
            seed=0,
            responsibility=data.get("responsibility", 1.0),  # checkpoints made before the option: 1
            spec=None if data.get("spec") is None else ObsActionSpec.from_dict(data["spec"]),
            braking_decel=data.get("braking_decel", 0.0),  # checkpoints made before the option: off
        )
        layer.model.load_state_dict(data["model"])
        return layer


def collect_random_walks(
    env: MultiAgentEnv, episodes: int, seed: int, step: float, horizon: int = 1
) -> SafetyDataset:
    """Algorithm 1 lines 2-8: drive ``env`` by random walks in action space for ``>= episodes`` episodes.

    Each agent's action starts uniform in [-1, 1]^2 and then moves by N(0, step^2), clipped to the
    box. Unlike independent uniform actions, which average out and keep agents slow, a walk holds a
    direction for a while, so the data also covers the fast approaches a trained policy flies.

    With ``horizon`` k > 1 an action is held for k steps and a sample pairs c_t with c_{t+k}: the
    layer then learns, and the correction enforces, the separation k steps ahead if the corrected
    action were held. With momentum, one step is often too short to brake (thesis form: k = 1).
    """
    rng = np.random.default_rng(seed)
    shape = (env.num_worlds, env.num_agents, 2)
    rows: list[tuple[np.ndarray, ...]] = []
    rounds = -(-episodes // env.num_worlds)
    for round_index in range(rounds):
        obs = env.reset(seed=seed + round_index)
        actions = rng.uniform(-1.0, 1.0, size=shape)
        for _ in range(env.episode_length // horizon):
            start_obs, start_constraints = obs, env.constraint_values()
            for _ in range(horizon):
                obs = env.step(actions.astype(np.float32)).obs
            rows.append((start_obs, actions, start_constraints, env.constraint_values(), obs))
            actions = np.clip(actions + step * rng.standard_normal(shape), -1.0, 1.0)
    return SafetyDataset(*(np.concatenate(column).astype(np.float32) for column in zip(*rows, strict=True)))


def fit_safety_layer(
    layer: SafetyLayer, data: SafetyDataset, updates: int, batch_size: int, lr: float, seed: int
) -> float:
    """Algorithm 1 lines 9-16: minimise ||c_next - (c + h + g^T a)||^2, c and c_next as augmented by
    :meth:`SafetyLayer.augment`; returns the final-epoch MSE."""
    rng = np.random.default_rng(seed)
    optimizer = torch.optim.Adam(layer.model.parameters(), lr=lr)
    columns = (
        data.obs,
        data.actions,
        layer.augment(data.obs, data.constraints),
        layer.augment(data.next_obs, data.next_constraints),
    )
    tensors = [torch.as_tensor(column) for column in columns]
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
