"""Trained policies as the rest of the system uses them: load a model, act, correct for safety.

A *model* is a checkpoint in the one format (:mod:`uavnav.checkpoint`): the shipped ones live in
``uavnav/models/NAME.pt`` (``uavnav models`` lists them); any checkpoint path works too, and
``fleet-n{N}-scripted`` names the scripted heading baseline of the fleet world.
"""

import importlib.resources
import re
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
import torch

from uavnav.checkpoint import load_checkpoint
from uavnav.contract import ObsActionSpec
from uavnav.errors import UserError
from uavnav.marl.networks import Activation, AgentMLPs, hidden_sizes_of
from uavnav.marl.safety import SafetyCorrection, SafetyLayer

__all__ = [
    "ActorPolicy",
    "LoadedModel",
    "ModelInfo",
    "Policy",
    "SafetyCorrection",
    "SafetyLayer",
    "list_models",
    "list_scripted_baselines",
    "load_model",
    "scripted_model_for",
    "shipped_model_path",
]

_SCRIPTED = re.compile(r"fleet-n(\d+)-scripted")


class Policy(Protocol):
    """Deterministic joint policy: observations (..., N, obs_dim) -> actions (..., N, 2) in [-1, 1]."""

    @property
    def spec(self) -> ObsActionSpec: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class ActorPolicy:
    """The N trained actors of a checkpoint, evaluated together, without exploration noise."""

    def __init__(
        self, spec: ObsActionSpec, actors: list[dict[str, torch.Tensor]], activation: Activation
    ) -> None:
        in_dim, hidden, out_dim = hidden_sizes_of(actors[0])
        if len(actors) != spec.num_agents or in_dim != spec.obs_dim or out_dim != spec.action_dim:
            raise UserError(
                f"checkpoint actors ({len(actors)} x {in_dim} -> {out_dim}) do not match its spec "
                f"({spec.num_agents} x {spec.obs_dim} -> {spec.action_dim})"
            )
        self._spec = spec
        self._actors = AgentMLPs(
            spec.num_agents, in_dim, hidden, out_dim, activation, torch.Generator(), output_tanh=True
        )
        self._actors.load_agent_state_dicts(actors)

    @property
    def spec(self) -> ObsActionSpec:
        return self._spec

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        return self._actors(torch.as_tensor(obs, dtype=torch.float32)).numpy()


class LoadedModel(NamedTuple):
    name: str
    algorithm: str
    spec: ObsActionSpec
    policy: Policy
    safety: SafetyLayer | None
    config: dict[str, Any]
    source: Path | None
    info: dict[str, Any]


class ModelInfo(NamedTuple):
    name: str
    world: str
    num_agents: int
    algorithm: str
    config: str  # the shipped training config that made it
    path: Path | None  # None for a scripted baseline: nothing was trained
    max_action_delay_steps: int = 0  # the link latency it was trained for (fleet: env.action_delay_*)


def shipped_model_path(name: str) -> Path:
    return Path(str(importlib.resources.files("uavnav.models") / f"{name}.pt"))


def _shipped_models_dir() -> Path:
    return Path(str(importlib.resources.files("uavnav.models")))


def load_model(name_or_path: str) -> LoadedModel:
    """A shipped model name, a checkpoint path, or ``fleet-n{N}-scripted``; one-line error otherwise."""
    scripted = _SCRIPTED.fullmatch(name_or_path)
    if scripted:
        return _scripted_model(int(scripted.group(1)))
    path = Path(name_or_path)
    if not (path.suffix == ".pt" or "/" in name_or_path or path.is_file()):
        path = shipped_model_path(name_or_path)
        if not path.is_file():
            known = ", ".join(m.name for m in list_models()) or "none"
            raise UserError(
                f"{name_or_path}: no such shipped model (shipped: {known}); pass a .pt path for a checkpoint"
            )
    checkpoint = load_checkpoint(path)
    activation_name = checkpoint.config.get("learner", {}).get("activation", Activation.TANH.value)
    policy = ActorPolicy(checkpoint.spec, checkpoint.actors, Activation(activation_name))
    safety = None if checkpoint.safety is None else SafetyLayer.from_dict(checkpoint.safety)
    return LoadedModel(
        name=path.parent.name if path.stem == "model" else path.stem,
        algorithm=checkpoint.algorithm,
        spec=checkpoint.spec,
        policy=policy,
        safety=safety,
        config=checkpoint.config,
        source=path,
        info=checkpoint.info,
    )


def _scripted_model(num_agents: int) -> LoadedModel:
    from uavnav.contract import fleet_spec
    from uavnav.envs.fleet import FleetEnvConfig

    return scripted_model_for(fleet_spec(num_agents, FleetEnvConfig(num_agents=num_agents).contract))


def scripted_model_for(env_spec: ObsActionSpec) -> LoadedModel:
    """The scripted heading controller built for a fleet world's own contract (its pitch limit
    and scales), e.g. to evaluate it in the world of a training config."""
    from uavnav.scripted import ScriptedHeadingPolicy

    num_agents = env_spec.num_agents
    return LoadedModel(
        name=f"fleet-n{num_agents}-scripted",
        algorithm="scripted",
        spec=env_spec,
        policy=ScriptedHeadingPolicy(env_spec),
        safety=None,
        config={"world": "fleet", "env": {"num_agents": num_agents}},
        source=None,
        info={},
    )


def list_models() -> list[ModelInfo]:
    """Every shipped model, sorted by name, with the config that made it."""
    infos = []
    for path in sorted(_shipped_models_dir().glob("*.pt")):
        checkpoint = load_checkpoint(path)
        env = checkpoint.config.get("env", {})
        infos.append(
            ModelInfo(
                name=path.parent.name if path.stem == "model" else path.stem,
                world=checkpoint.spec.world,
                num_agents=checkpoint.spec.num_agents,
                algorithm=checkpoint.algorithm,
                config=str(checkpoint.info.get("config_name", "?")),
                path=path,
                max_action_delay_steps=int(env.get("action_delay_steps", 0))
                + int(env.get("action_delay_jitter_steps", 0)),
            )
        )
    return sorted(infos, key=lambda info: info.name)


SCRIPTED_BASELINE_SIZES = (3, 5)


def list_scripted_baselines() -> list[ModelInfo]:
    """The fleet world's scripted heading controllers that missions and ``uavnav eval`` can name
    (``fleet-n{N}-scripted`` works for any N; these are the sizes of the shipped missions)."""
    return [
        ModelInfo(
            name=f"fleet-n{n}-scripted",
            world="fleet",
            num_agents=n,
            algorithm="scripted",
            config="- (not trained: uavnav/scripted.py)",
            path=None,
        )
        for n in SCRIPTED_BASELINE_SIZES
    ]
