"""The ``uavnav train`` config schema, ``TrainConfig``, and how a config file or shipped name is loaded.

Defaults are the thesis's hyperparameters for the 2D world (Tables 5.3 and 5.4: learning rate 0.01,
tau 0.01, hidden width 64, buffer 1e6, batch 1024, 25 000 exploration episodes, noise 0.4 -> 0.0,
one training thread). Where the thesis is silent we take the reference MADDPG implementation's
values and say so (gamma 0.95, OU theta 0.15 / sigma 0.2, an update every 100 environment steps,
gradient-norm clip 0.5). The shipped ``configs/train/particle-*.yaml`` are the faster *tuned* preset
(many parallel worlds, smaller learning rates); see docs/results-particle.md for which is which.

A file names its world with ``world: particle`` or ``world: fleet`` and gives that world's settings
under ``env:`` (keys of :class:`uavnav.envs.particle.ParticleWorldConfig` or
:class:`uavnav.envs.fleet.FleetEnvConfig`, imported only when needed)::

    algorithm: safe-maddpg
    world: particle
    env: {num_agents: 3}
    num_worlds: 64
    learner: {actor_lr: 0.001, critic_lr: 0.001, steps_per_update: 1}
"""

import dataclasses
import enum
import importlib.resources
from pathlib import Path
from typing import Any

from uavnav.config import InvalidValue, from_mapping, read_yaml, setting, to_mapping
from uavnav.errors import ConfigError
from uavnav.marl.networks import Activation
from uavnav.marl.safety import SafetyInputs


class Algorithm(enum.Enum):
    MADDPG = "maddpg"
    PER_MADDPG = "per-maddpg"
    SAFE_MADDPG = "safe-maddpg"


class WorldKind(enum.Enum):
    PARTICLE = "particle"
    FLEET = "fleet"


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Networks, optimisers and the update schedule of MADDPG (thesis Table 5.3)."""

    actor_lr: float = setting(0.01, gt=0)
    critic_lr: float = setting(0.01, gt=0)
    tau: float = setting(0.01, gt=0, le=1)
    gamma: float = setting(0.95, ge=0, lt=1)
    hidden: tuple[int, ...] = (64, 64)
    activation: Activation = Activation.TANH
    batch_size: int = setting(1024, ge=1)
    buffer_size: int = setting(1_000_000, ge=1)
    steps_per_update: int = setting(100, ge=1)  # vectorised env steps (each B transitions) per update round
    updates_per_round: int = setting(1, ge=1)
    warmup_transitions: int = setting(1024, ge=1)
    grad_clip: float = setting(0.5, gt=0)
    action_penalty: float = setting(1e-3, ge=0)
    shared_actor: bool = False  # one actor for all agents (parameter sharing); critics stay per agent

    def __post_init__(self) -> None:
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise InvalidValue("hidden", list(self.hidden), "a non-empty list of positive layer widths")
        if self.warmup_transitions < self.batch_size:
            raise InvalidValue(
                "warmup_transitions", self.warmup_transitions, f">= batch_size ({self.batch_size})"
            )


@dataclasses.dataclass(frozen=True)
class ExplorationConfig:
    """Training length and OU noise annealed from init to final scale (thesis Table 5.4)."""

    episodes: int = setting(25_000, ge=1)
    exploration_episodes: int = setting(25_000, ge=1)
    # the first episodes are flown by the world's scripted baseline plus the same noise, stored in
    # replay like any other (demonstrations, as in DDPGfD; 0 = pure MADDPG as in the thesis)
    demonstration_episodes: int = setting(0, ge=0)
    imitation_updates: int = setting(0, ge=0)  # behaviour-cloning steps on replay once they are flown
    init_noise_scale: float = setting(0.4, ge=0)
    final_noise_scale: float = setting(0.0, ge=0)
    ou_theta: float = setting(0.15, ge=0)
    ou_sigma: float = setting(0.2, ge=0)


@dataclasses.dataclass(frozen=True)
class PerConfig:
    """Proportional prioritized replay (used by ``per-maddpg``); beta anneals to 1 over training."""

    alpha: float = setting(0.6, ge=0)
    beta_start: float = setting(0.4, ge=0, le=1)
    epsilon: float = setting(1e-6, gt=0)


@dataclasses.dataclass(frozen=True)
class SafetyConfig:
    """Phase 1 of Algorithm 1 (used by ``safe-maddpg``) and the correction's settings."""

    random_walk_episodes: int = setting(1000, ge=1)
    random_walk_step: float = setting(0.3, ge=0)  # std of the per-step change of a random-walk action
    horizon_steps: int = setting(1, ge=1)  # constraints are predicted this many steps ahead (thesis: 1)
    updates: int = setting(5000, ge=1)
    batch_size: int = setting(1024, ge=1)
    lr: float = setting(1e-3, gt=0)
    hidden: tuple[int, ...] = (64, 64)
    inputs: SafetyInputs = SafetyInputs.OWN_OBSERVATION
    learn_drift: bool = False
    partner_actions: bool = False
    margin: float = setting(0.0, ge=0)
    slack_penalty: float = setting(1e6, gt=0)
    responsibility: float = setting(1.0, gt=0, le=1)  # share of a pair's excess each agent removes
    # > 0: constraints include each pair's braking distance closing^2 / (2 braking_decel); 0 = off
    braking_decel: float = setting(0.0, ge=0)

    def __post_init__(self) -> None:
        if self.responsibility < 1.0 and not self.partner_actions:
            raise InvalidValue(
                "responsibility", self.responsibility, "1 unless partner_actions is true (a pair's share)"
            )


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    algorithm: Algorithm
    world: WorldKind = WorldKind.PARTICLE
    env: Any = dataclasses.field(default_factory=dict)  # the world's typed config after loading
    seed: int = setting(0, ge=0)
    num_worlds: int = setting(1, ge=1)  # B parallel worlds stepped together
    learner: LearnerConfig = dataclasses.field(default_factory=LearnerConfig)
    exploration: ExplorationConfig = dataclasses.field(default_factory=ExplorationConfig)
    per: PerConfig = dataclasses.field(default_factory=PerConfig)
    safety: SafetyConfig = dataclasses.field(default_factory=SafetyConfig)
    log_interval_episodes: int = setting(100, ge=1)
    checkpoint_interval_episodes: int = setting(1000, ge=1)

    @property
    def num_agents(self) -> int:
        return int(self.env.num_agents)


def world_schema(kind: WorldKind) -> type:
    """The config dataclass of a world, imported lazily (the fleet world may not be installed)."""
    if kind is WorldKind.PARTICLE:
        from uavnav.envs.particle import ParticleWorldConfig

        return ParticleWorldConfig
    from uavnav.envs.fleet import FleetEnvConfig

    return FleetEnvConfig


def world_config_from_mapping(world: WorldKind, env: object, source: str) -> Any:
    """The typed config of ``world`` from its ``env:`` mapping; errors name keys as ``env.KEY``."""
    env_raw = env if isinstance(env, dict) else to_mapping(env)
    section = dataclasses.make_dataclass("EnvSection", [("env", world_schema(world))])
    return from_mapping(section, {"env": env_raw}, source=source).env


def train_config_from_mapping(data: object, source: str) -> TrainConfig:
    """Build a :class:`TrainConfig` from parsed YAML (or a checkpoint's stored config)."""
    config = from_mapping(TrainConfig, data, source=source)
    env = world_config_from_mapping(config.world, config.env, source)
    if config.world is WorldKind.FLEET and config.num_worlds != 1:
        raise ConfigError(
            f"{source}: key 'num_worlds': got {config.num_worlds}, expected 1 for the fleet world"
        )
    return dataclasses.replace(config, env=env)


def shipped_config_path(name: str) -> Path:
    """The file of a shipped training config ``name`` (``configs/train/NAME.yaml``)."""
    return Path(str(importlib.resources.files("uavnav.configs") / "train" / f"{name}.yaml"))


def shipped_config_names() -> list[str]:
    folder = importlib.resources.files("uavnav.configs") / "train"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def resolve_config_path(name_or_path: str) -> Path:
    """A path to an existing file, else a shipped config name; a one-line error if neither."""
    path = Path(name_or_path)
    if path.is_file() or path.suffix in (".yaml", ".yml") or "/" in name_or_path:
        return path
    shipped = shipped_config_path(name_or_path)
    if shipped.is_file():
        return shipped
    known = ", ".join(shipped_config_names()) or "none"
    raise ConfigError(f"{name_or_path}: no such config file or shipped config (shipped: {known})")


def load_train_config(name_or_path: str) -> tuple[TrainConfig, Path]:
    """Load a training config from a file or a shipped name; returns it and the file it came from."""
    path = resolve_config_path(name_or_path)
    return train_config_from_mapping(read_yaml(path), source=str(path)), path
