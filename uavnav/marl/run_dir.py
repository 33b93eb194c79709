"""A training run directory: the config that made it, its metrics, its model and its resume state.

    RUN_DIR/config.yaml    the training config, as loaded (all defaults filled in)
    RUN_DIR/metrics.csv    one row per logging interval (see :data:`METRIC_COLUMNS`)
    RUN_DIR/model.pt       the latest policy in the one checkpoint format (uavnav.checkpoint)
    RUN_DIR/resume.pt      everything else needed to continue: optimisers, target networks, replay,
                           RNG and noise state, counters; written atomically after model.pt

``model.pt``, ``resume.pt`` and ``metrics.csv`` are written together at each checkpoint, so a run
killed at any moment resumes from the last checkpoint with the rows logged up to it.
"""

import csv
import io
from pathlib import Path
from typing import Any

import torch

from uavnav.atomic import write_atomically, write_text_atomically
from uavnav.errors import UserError

CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.csv"
MODEL_FILE = "model.pt"
RESUME_FILE = "resume.pt"


def metric_columns(num_agents: int) -> list[str]:
    """The metrics.csv header for N agents."""
    return [
        "episodes",
        "env_steps",
        "updates",
        "wall_time_s",
        "noise_scale",
        "mean_reward",
        *(f"reward_agent_{i}" for i in range(num_agents)),
        "collisions_per_episode",
        "collisions_per_1000_episodes",
        "success_rate",
        "interventions_per_episode",
        "infeasible_per_episode",
        "min_separation",
        "critic_loss",
        "actor_loss",
        "q_current",
        "q_target",
    ]


def write_metrics(run_dir: Path, columns: list[str], rows: list[dict[str, float]]) -> None:
    """Rewrite metrics.csv atomically with ``rows`` (a run has at most a few thousand rows)."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {key: f"{value:.6g}" if isinstance(value, float) else value for key, value in row.items()}
        )
    write_text_atomically(run_dir / METRICS_FILE, text.getvalue())


def read_metrics(run_dir: Path) -> list[dict[str, float]]:
    path = Path(run_dir) / METRICS_FILE
    if not path.is_file():
        raise UserError(f"{run_dir}: not a training run directory (no {METRICS_FILE})")
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        rows = []
        for row in reader:
            try:
                rows.append({key: float(value) for key, value in row.items()})
            except (TypeError, ValueError):
                raise UserError(f"{path}: line {reader.line_num} is not a complete row of numbers") from None
        return rows


def save_resume_state(run_dir: Path, state: dict[str, Any]) -> None:
    write_atomically(run_dir / RESUME_FILE, lambda handle: torch.save(state, handle))


def load_resume_state(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / RESUME_FILE
    if not path.is_file():
        raise UserError(
            f"{run_dir}: no {RESUME_FILE} to resume from "
            "(not a run directory, or killed before its first checkpoint)"
        )
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a truncated or foreign file
        raise UserError(f"{path}: cannot be read as resume state ({type(exc).__name__})") from None
