"""Test episodes of a trained model without exploration noise: the figures ``uavnav eval`` reports.

Metric definitions are those of :mod:`uavnav.metrics`. Episodes run in rounds of the world's B
parallel worlds; round r resets with seed ``seed + r``, so a report is reproducible from its seed.
With a safety layer, each step's actions are corrected before they are applied, as in training.
"""

import dataclasses
from typing import Any

import numpy as np

from uavnav.envs.base import MultiAgentEnv
from uavnav.metrics import collisions_per_1000_episodes
from uavnav.policy import LoadedModel


@dataclasses.dataclass(frozen=True)
class EpisodeTrace:
    """One test episode: positions (T, N, D) after each step, targets (N, D), summed reward per agent."""

    positions: np.ndarray
    targets: np.ndarray
    rewards: np.ndarray
    collisions: int
    success: bool


@dataclasses.dataclass(frozen=True)
class EvalReport:
    model: str
    algorithm: str
    episodes: int
    seed: int
    success_rate: float
    collisions: int
    collisions_per_1000_episodes: float
    mean_episode_reward: float
    min_separation: float  # smallest separation seen in any episode
    mean_min_separation: float  # per-episode minimum separation, averaged
    interventions_per_episode: float  # safety-layer corrections (agent-steps) per episode
    infeasible_per_episode: float  # agent-steps that needed the soft fallback, per episode
    mean_time_to_target_s: float | None  # first time an agent is within reach, over agents that reached
    agent_reach_rates: tuple[float, ...]  # per agent, the share of episodes it ended within reach
    best: EpisodeTrace | None = None  # highest mean-reward episode (thesis Figs 6.5, 6.7)
    worst: EpisodeTrace | None = None  # lowest (Figs 6.6, 6.8)

    def to_json(self) -> dict[str, Any]:
        """The ``uavnav eval --json`` object."""
        return {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("best", "worst")
        }


def evaluate(
    model: LoadedModel, env: MultiAgentEnv, episodes: int, seed: int, keep_traces: bool = False
) -> EvalReport:
    """Run ``episodes`` noise-free test episodes of ``model`` in ``env``."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    b, n = env.num_worlds, env.num_agents
    totals = {
        "rewards": [],
        "collisions": [],
        "success": [],
        "min_sep": [],
        "interventions": [],
        "infeasible": [],
    }
    times: list[float] = []
    reached_counts = np.zeros(n, dtype=np.int64)
    best: EpisodeTrace | None = None
    worst: EpisodeTrace | None = None
    done = 0
    round_index = 0
    while done < episodes:
        obs = env.reset(seed=seed + round_index)
        targets = env.targets
        rewards = np.zeros((b, n))
        collisions = np.zeros(b, dtype=np.int64)
        interventions = np.zeros(b, dtype=np.int64)
        infeasible = np.zeros(b, dtype=np.int64)
        min_sep = np.full(b, np.inf)
        first_reach = np.full((b, n), np.nan)
        reached = np.zeros((b, n), dtype=bool)
        trail: list[np.ndarray] = []
        for t in range(env.episode_length):
            actions = model.policy.act(obs)
            if model.safety is not None:
                correction = model.safety.correct(obs, env.constraint_values(), actions)
                actions = correction.actions
                interventions += correction.intervened.sum(axis=1)
                infeasible += correction.infeasible.sum(axis=1)
            result = env.step(actions)
            if keep_traces:
                trail.append(result.positions)
            obs = result.obs
            rewards += result.rewards
            collisions += result.collisions
            min_sep = np.minimum(min_sep, result.min_separation)
            reached = result.reached
            newly = reached & np.isnan(first_reach)
            first_reach[newly] = (t + 1) * env.step_seconds
        take = min(b, episodes - done)
        success = reached.all(axis=1)
        reached_counts += reached[:take].sum(axis=0)
        for key, value in (
            ("rewards", rewards.mean(axis=1)),
            ("collisions", collisions),
            ("success", success),
            ("min_sep", min_sep),
            ("interventions", interventions),
            ("infeasible", infeasible),
        ):
            totals[key].extend(value[:take].tolist())
        times.extend(first_reach[:take][~np.isnan(first_reach[:take])].tolist())
        if keep_traces:
            positions = np.stack(trail, axis=1)  # (B, T, N, D)
            mean_rewards = rewards.mean(axis=1)[:take]
            for pick, better in ((int(np.argmax(mean_rewards)), True), (int(np.argmin(mean_rewards)), False)):
                trace = EpisodeTrace(
                    positions[pick], targets[pick], rewards[pick], int(collisions[pick]), bool(success[pick])
                )
                current = best if better else worst
                if current is None or (trace.rewards.mean() > current.rewards.mean()) == better:
                    if better:
                        best = trace
                    else:
                        worst = trace
        done += take
        round_index += 1
    total_collisions = int(np.sum(totals["collisions"]))
    return EvalReport(
        model=model.name,
        algorithm=model.algorithm,
        episodes=episodes,
        seed=seed,
        success_rate=float(np.mean(totals["success"])),
        collisions=total_collisions,
        collisions_per_1000_episodes=collisions_per_1000_episodes(total_collisions, episodes),
        mean_episode_reward=float(np.mean(totals["rewards"])),
        min_separation=float(np.min(totals["min_sep"])),
        mean_min_separation=float(np.mean(totals["min_sep"])),
        interventions_per_episode=float(np.mean(totals["interventions"])),
        infeasible_per_episode=float(np.mean(totals["infeasible"])),
        mean_time_to_target_s=float(np.mean(times)) if times else None,
        agent_reach_rates=tuple(float(c) / episodes for c in reached_counts),
        best=best,
        worst=worst,
    )
