"""The one checkpoint format: actors, safety layer, the obs/action spec and the config that made it.

A checkpoint is a ``torch.save`` of plain data (tensors, numbers, strings, lists, dicts), so it loads
with ``weights_only=True``: opening a file never runs code from it. It is written atomically.
Training-resume state (optimisers, replay, RNG) is a separate file owned by the trainer.
"""

import dataclasses
from pathlib import Path
from typing import Any

import torch

from uavnav.atomic import write_atomically
from uavnav.contract import ObsActionSpec
from uavnav.errors import UserError

CHECKPOINT_FORMAT = 1


@dataclasses.dataclass
class Checkpoint:
    """Everything needed to act with a trained policy, and to know where it came from.

    ``actors`` holds one ``state_dict`` per agent for an MLP with ``actor_hidden`` layer sizes.
    ``safety`` is ``None`` or the safety layer's own dict (its state dicts and settings).
    ``info`` carries provenance such as training wall time and episodes.
    """

    algorithm: str
    spec: ObsActionSpec
    config: dict[str, Any]
    actors: list[dict[str, torch.Tensor]]
    actor_hidden: tuple[int, ...]
    safety: dict[str, Any] | None = None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)


def save_checkpoint(path: Path, checkpoint: Checkpoint) -> None:
    payload = {
        "format": CHECKPOINT_FORMAT,
        "algorithm": checkpoint.algorithm,
        "spec": checkpoint.spec.to_dict(),
        "config": checkpoint.config,
        "actors": checkpoint.actors,
        "actor_hidden": list(checkpoint.actor_hidden),
        "safety": checkpoint.safety,
        "info": checkpoint.info,
    }
    write_atomically(Path(path), lambda handle: torch.save(payload, handle))


def load_checkpoint(path: Path) -> Checkpoint:
    """Load a checkpoint, or raise a one-line :class:`UserError` saying why it cannot be used."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such checkpoint")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise UserError(f"{path}: not a uavnav checkpoint ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else None
        raise UserError(f"{path}: checkpoint format {found!r}, expected {CHECKPOINT_FORMAT}")
    if "maddpg" in payload and "algorithm" not in payload:  # a training run's resume.pt
        raise UserError(
            f"{path}: the resume state of a training run (for 'uavnav train --resume {path.parent}'), "
            f"not a model; the run's model is {path.parent / 'model.pt'}"
        )
    try:
        return Checkpoint(
            algorithm=payload["algorithm"],
            spec=ObsActionSpec.from_dict(payload["spec"]),
            config=payload["config"],
            actors=payload["actors"],
            actor_hidden=tuple(payload["actor_hidden"]),
            safety=payload["safety"],
            info=payload["info"],
        )
    except (KeyError, TypeError) as exc:
        raise UserError(f"{path}: checkpoint is missing or has a malformed field ({exc})") from None
