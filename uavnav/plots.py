"""Training and test figures of thesis Sec. 6.1 (Figs 6.1-6.8), drawn from run directories.

- Fig 6.1 mean training reward and Fig 6.2 collisions per 1000 episodes, against training episodes,
  one curve per run, from each run's metrics.csv;
- Fig 6.3 training collisions per 1000 episodes against N (mean over the last fifth of training);
- Fig 6.4 test-time collisions per 1000 episodes against N, averaged over ``test_runs`` evaluation
  runs of every run's final model (and over runs of the same algorithm and N);
- Figs 6.5-6.8 the trajectories of the highest- and lowest-reward test episodes of every run.
"""

import dataclasses
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from uavnav.evaluation import EpisodeTrace, EvalReport


@dataclasses.dataclass(frozen=True)
class RunCurves:
    """What the figures need from one run directory."""

    label: str  # e.g. "safe-maddpg N=3"
    algorithm: str
    num_agents: int
    rows: list[dict[str, float]]


def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    if len(values) < width or width < 2:
        return values
    kernel = np.ones(width) / width
    padded = np.concatenate([np.full(width - 1, values[0]), values])
    return np.convolve(padded, kernel, mode="valid")


def _curve_figure(runs: list[RunCurves], column: str, ylabel: str, title: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for run in runs:
        x = np.array([r["episodes"] for r in run.rows])
        y = np.array([r[column] for r in run.rows])
        ax.plot(x, _smooth(y, max(1, len(y) // 30)), label=run.label)
    return _save_line_figure(fig, ax, "training episodes", ylabel, title, path)


def _per_agent_count_figure(
    points: dict[str, dict[int, list[float]]], ylabel: str, title: str, path: Path
) -> Path:
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for algorithm, by_n in sorted(points.items()):
        ns = sorted(by_n)
        ax.plot(ns, [np.mean(by_n[n]) for n in ns], marker="o", label=algorithm)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return _save_line_figure(fig, ax, "number of UAVs N", ylabel, title, path)


def _save_line_figure(fig: Figure, ax: Axes, xlabel: str, ylabel: str, title: str, path: Path) -> Path:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_training_figures(runs: list[RunCurves], out_dir: Path) -> list[Path]:
    """Figs 6.1, 6.2 and 6.3."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [
        _curve_figure(
            runs,
            "mean_reward",
            "mean episode reward",
            "Mean training reward (Fig 6.1)",
            out_dir / "fig6_1_mean_training_reward.png",
        ),
        _curve_figure(
            runs,
            "collisions_per_1000_episodes",
            "collisions per 1000 episodes",
            "Collisions per 1000 episodes during training (Fig 6.2)",
            out_dir / "fig6_2_training_collisions.png",
        ),
    ]
    by_algorithm: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        tail = run.rows[-max(1, len(run.rows) // 5) :]
        by_algorithm[run.algorithm][run.num_agents].append(
            float(np.mean([r["collisions_per_1000_episodes"] for r in tail]))
        )
    written.append(
        _per_agent_count_figure(
            by_algorithm,
            "collisions per 1000 episodes",
            "Training collisions against N (Fig 6.3)",
            out_dir / "fig6_3_collisions_vs_agents.png",
        )
    )
    return written


def plot_test_collisions(reports: dict[tuple[str, int], list[EvalReport]], out_dir: Path) -> Path:
    """Fig 6.4 from test reports keyed by (algorithm, N)."""
    points: dict[str, dict[int, list[float]]] = defaultdict(dict)
    for (algorithm, n), runs in reports.items():
        points[algorithm][n] = [r.collisions_per_1000_episodes for r in runs]
    count = max(len(r) for r in reports.values())
    return _per_agent_count_figure(
        points,
        "test collisions per 1000 episodes",
        f"Test-time collisions, mean of {count} runs (Fig 6.4)",
        out_dir / "fig6_4_test_collisions_vs_agents.png",
    )


def plot_trajectory(trace: EpisodeTrace, title: str, path: Path) -> Path:
    """An episode's paths (start o, target x), as in thesis Figs 6.5-6.8."""
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(trace.positions.shape[1]):
        colour = colours[i % len(colours)]
        path_xy = trace.positions[:, i, :2]
        ax.plot(path_xy[:, 0], path_xy[:, 1], color=colour, lw=1.5)
        ax.plot(*path_xy[0], "o", color=colour)
        ax.plot(*trace.targets[i, :2], "x", color=colour, ms=10, mew=2)
    ax.set_title(f"{title}\nmean reward {trace.rewards.mean():.2f}, {trace.collisions} collisions")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
