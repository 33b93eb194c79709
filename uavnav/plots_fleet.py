"""The 3D fleet world's figures of thesis Sec. 6.2 (Figs 6.9-6.15), drawn from fleet run directories.

- Fig 6.9 mean training reward (all agents, and agent 0 as the thesis shows), against episodes;
- Fig 6.10 test-time collisions per 1000 episodes, MADDPG against Safe-MADDPG, each the mean (and
  spread) of ``test_runs`` evaluation runs of a run's final model, as in the thesis (3 runs);
- Figs 6.11 and 6.12 the pitch and yaw actions of every agent against the time step of one
  noise-free evaluation episode (what the actor outputs, after the safety layer if it has one);
- Fig 6.13 the critic's current Q against the TD target, batch means, over training;
- Fig 6.14 the policy (actor) and value (critic) losses over training;
- Fig 6.15 the 3D trajectories of that evaluation episode: the deterministic ascent from the ground
  (drawn as a vertical segment: it is level and not part of the policy's episode), then the flight
  to the targets, with altitude positive up.
"""

import dataclasses
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from uavnav.envs.base import MultiAgentEnv
from uavnav.evaluation import EvalReport
from uavnav.plots import RunCurves
from uavnav.policy import LoadedModel


@dataclasses.dataclass(frozen=True)
class EpisodeFlight:
    """One noise-free episode: positions (T + 1, N, 3) NED from the end of the ascent, actions
    (T, N, 2) as applied, targets (N, 3)."""

    positions: np.ndarray
    actions: np.ndarray
    targets: np.ndarray


def fly_episode(model: LoadedModel, env: MultiAgentEnv, seed: int) -> EpisodeFlight:
    """Run one test episode of a B = 1 world, recording the applied actions and the positions."""
    obs = env.reset(seed=seed)
    positions = [np.asarray(env.state.pos_ned)[None]]  # type: ignore[attr-defined]
    actions = []
    for _ in range(env.episode_length):
        action = model.policy.act(obs)
        if model.safety is not None:
            action = model.safety.correct(obs, env.constraint_values(), action).actions
        result = env.step(action)
        actions.append(action[0])
        positions.append(result.positions)
        obs = result.obs
    return EpisodeFlight(np.concatenate(positions), np.stack(actions), env.targets[0])


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _series(run: RunCurves, column: str) -> tuple[np.ndarray, np.ndarray]:
    return (
        np.array([r["episodes"] for r in run.rows]),
        np.array([r[column] for r in run.rows], dtype=float),
    )


def plot_training_reward(runs: list[RunCurves], path: Path) -> Path:
    """Fig 6.9."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for run in runs:
        x, mean = _series(run, "mean_reward")
        _, agent0 = _series(run, "reward_agent_0")
        (line,) = ax.plot(x, mean, label=f"{run.label}: mean of agents")
        ax.plot(x, agent0, color=line.get_color(), alpha=0.45, linestyle="--", label=f"{run.label}: agent 0")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("episode reward")
    ax.set_title("Mean training reward (fleet world, cf. thesis Fig 6.9)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_test_collisions(reports: dict[str, list[EvalReport]], path: Path) -> Path:
    """Fig 6.10: bars of the mean over evaluation runs, whiskers from the smallest to the largest."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    labels = sorted(reports)
    for x, label in enumerate(labels):
        values = np.array([r.collisions_per_1000_episodes for r in reports[label]])
        mean = float(values.mean())
        ax.bar(x, mean, color=f"C{x}", width=0.6)
        ax.errorbar(x, mean, yerr=[[mean - values.min()], [values.max() - mean]], color="black", capsize=6)
        ax.annotate(f"{mean:.1f}", (x, mean), textcoords="offset points", xytext=(0, 8), ha="center")
    runs = {len(v) for v in reports.values()}
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylabel("test-time collisions per 1000 episodes")
    ax.set_title(f"Test-time collisions, mean of {'/'.join(map(str, sorted(runs)))} runs (cf. Fig 6.10)")
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)


def plot_action(flight: EpisodeFlight, index: int, name: str, label: str, path: Path) -> Path:
    """Figs 6.11 (pitch, ``index`` 0) and 6.12 (yaw, ``index`` 1)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    steps = np.arange(1, len(flight.actions) + 1)
    for agent in range(flight.actions.shape[1]):
        ax.plot(steps, flight.actions[:, agent, index], label=f"UAV {agent}")
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("time step")
    ax.set_ylabel(f"{name} action (+1 = {'nose down, forward' if index == 0 else 'yaw right'})")
    ax.set_title(f"{name.capitalize()} value of an evaluation episode ({label})")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def plot_q_values(runs: list[RunCurves], path: Path) -> Path:
    """Fig 6.13."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for run in runs:
        x, current = _series(run, "q_current")
        _, target = _series(run, "q_target")
        (line,) = ax.plot(x, current, label=f"{run.label}: current Q")
        ax.plot(x, target, color=line.get_color(), linestyle="--", label=f"{run.label}: target Q")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("batch mean of Q")
    ax.set_title("Critic: current vs target Q-value (cf. Fig 6.13)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_losses(runs: list[RunCurves], path: Path) -> Path:
    """Fig 6.14."""
    fig, (policy_ax, value_ax) = plt.subplots(1, 2, figsize=(11, 4.2))
    for run in runs:
        x, actor = _series(run, "actor_loss")
        _, critic = _series(run, "critic_loss")
        policy_ax.plot(x, actor, label=run.label)
        value_ax.plot(x, critic, label=run.label)
    for ax, title in ((policy_ax, "Policy loss"), (value_ax, "Value function loss")):
        ax.set_xlabel("training episodes")
        ax.set_title(f"{title} (cf. Fig 6.14)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_trajectories(flight: EpisodeFlight, label: str, path: Path) -> Path:
    """Fig 6.15: north, east and altitude (up) of every UAV, with its target."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for agent in range(flight.positions.shape[1]):
        color = f"C{agent}"
        north, east, up = (
            flight.positions[:, agent, 0],
            flight.positions[:, agent, 1],
            -flight.positions[:, agent, 2],
        )
        ax.plot([north[0], north[0]], [east[0], east[0]], [0.0, up[0]], color=color, linestyle=":")
        ax.plot(north, east, up, color=color, label=f"UAV {agent}")
        ax.scatter(north[0], east[0], 0.0, color=color, marker="s")
        target = flight.targets[agent]
        ax.scatter(target[0], target[1], -target[2], color=color, marker="*", s=120)
    ax.set_xlabel("north (m)")
    ax.set_ylabel("east (m)")
    ax.set_zlabel("altitude (m)")
    ax.set_zlim(0.0, max(1.5, float(-flight.positions[:, :, 2].min()) + 0.2))
    ax.set_title(f"UAV trajectories of an evaluation episode ({label})\nsquare: spawn, star: target")
    ax.legend()
    return _save(fig, path)


def plot_fleet_figures(
    runs: list[RunCurves],
    reports: dict[str, list[EvalReport]],
    flights: dict[str, EpisodeFlight],
    out_dir: Path,
) -> list[Path]:
    """Every Sec. 6.2 figure that the given runs, evaluation reports and flights can draw."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    if runs:
        written += [
            plot_training_reward(runs, out_dir / "fig6_9_fleet_training_reward.png"),
            plot_q_values(runs, out_dir / "fig6_13_fleet_q_values.png"),
            plot_losses(runs, out_dir / "fig6_14_fleet_losses.png"),
        ]
    if reports:
        written.append(plot_test_collisions(reports, out_dir / "fig6_10_fleet_test_collisions.png"))
    for label, flight in flights.items():
        stem = label.replace(" ", "_").replace("=", "")
        written += [
            plot_action(flight, 0, "pitch", label, out_dir / f"fig6_11_fleet_pitch_{stem}.png"),
            plot_action(flight, 1, "yaw", label, out_dir / f"fig6_12_fleet_yaw_{stem}.png"),
            plot_trajectories(flight, label, out_dir / f"fig6_15_fleet_trajectories_{stem}.png"),
        ]
    return written


def group_reports(labelled: list[tuple[str, EvalReport]]) -> dict[str, list[EvalReport]]:
    grouped: dict[str, list[EvalReport]] = defaultdict(list)
    for label, report in labelled:
        grouped[label].append(report)
    return dict(grouped)
