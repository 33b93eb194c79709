"""The training loop of thesis Algorithm 1 for MADDPG, PER-MADDPG and Safe-MADDPG.

Read top to bottom it is the pseudocode: (Safe-MADDPG only) phase 1 trains the safety layer from
random walks; then every round of B parallel episodes resets the worlds, and at each step the
actors act with OU noise, the safety layer corrects the actions, the worlds step, the corrected
transition is stored, ``obs = next_obs``, and every ``steps_per_update`` steps the learner updates
from a replay minibatch. Metrics are logged per interval and a checkpoint is written atomically
every ``checkpoint_interval_episodes`` (see :mod:`uavnav.marl.run_dir`), so a killed run resumes
exactly where its last checkpoint left it: the resumed run produces the same numbers as one that
was never interrupted.

Seeds: networks from ``seed``; replay sampling, noise and the world seeds from one numpy Generator
seeded with ``seed``. Every world seed training uses is >= 2**30, so evaluation seeds below that
(``uavnav eval --seed S`` uses S, S + 1, ...) are never episodes the policy was trained on.
"""

import dataclasses
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from uavnav.checkpoint import Checkpoint, save_checkpoint
from uavnav.config import dump_yaml, to_mapping
from uavnav.envs.base import MultiAgentEnv
from uavnav.errors import ConfigError
from uavnav.marl import run_dir as layout
from uavnav.marl.maddpg import MADDPG, MaddpgSettings
from uavnav.marl.noise import OUNoise, annealed_scale
from uavnav.marl.replay import PrioritizedReplayBuffer, ReplayBuffer
from uavnav.marl.safety import SafetyLayer, collect_random_walks, fit_safety_layer
from uavnav.training_config import Algorithm, TrainConfig

TRAINING_SEED_BASE = 2**30
RESUME_FORMAT = 1

EnvFactory = Callable[[int], MultiAgentEnv]
Demonstrator = Callable[[np.ndarray], np.ndarray]  # a Policy's act: observations -> actions in [-1, 1]


@dataclasses.dataclass
class TrainSummary:
    run_dir: Path
    episodes: int
    wall_time_s: float
    last_row: dict[str, float]


class _Window:
    """Per-episode figures since the last metrics row, and the per-update learner figures."""

    def __init__(self) -> None:
        self.episodes: dict[str, list[Any]] = {
            k: [] for k in ("rewards", "collisions", "success", "interventions", "infeasible", "min_sep")
        }
        self.updates: dict[str, list[float]] = {
            k: [] for k in ("critic_loss", "actor_loss", "q_current", "q_target")
        }

    def state(self) -> dict[str, Any]:
        return {"episodes": self.episodes, "updates": self.updates}

    def load(self, state: dict[str, Any]) -> None:
        self.episodes, self.updates = state["episodes"], state["updates"]


class Trainer:
    """One training run in ``run_dir``; build with :meth:`start` or :meth:`resume`, then :meth:`run`."""

    def __init__(
        self,
        config: TrainConfig,
        make_env: EnvFactory,
        run_dir: Path,
        config_name: str,
        demonstrator: Demonstrator | None = None,
    ) -> None:
        if config.exploration.demonstration_episodes > 0 and demonstrator is None:
            raise ConfigError(
                "exploration.demonstration_episodes: this world has no scripted baseline to demonstrate"
            )
        self.demonstrator = demonstrator
        self.config = config
        self.config_name = config_name
        self.run_dir = Path(run_dir)
        self.env = make_env(config.num_worlds)
        spec = self.env.spec
        self.num_agents, self.obs_dim, self.action_dim = spec.num_agents, spec.obs_dim, spec.action_dim
        learner = config.learner
        self.maddpg = MADDPG(
            self.num_agents,
            self.obs_dim,
            self.action_dim,
            MaddpgSettings(
                actor_lr=learner.actor_lr,
                critic_lr=learner.critic_lr,
                tau=learner.tau,
                gamma=learner.gamma,
                actor_hidden=learner.hidden,
                critic_hidden=learner.hidden,
                activation=learner.activation,
                grad_clip=learner.grad_clip,
                action_penalty=learner.action_penalty,
                shared_actor=learner.shared_actor,
            ),
            seed=config.seed,
        )
        buffer_args = (learner.buffer_size, self.num_agents, self.obs_dim, self.action_dim)
        self.buffer: ReplayBuffer = (
            PrioritizedReplayBuffer(*buffer_args, alpha=config.per.alpha, epsilon=config.per.epsilon)
            if config.algorithm is Algorithm.PER_MADDPG
            else ReplayBuffer(*buffer_args)
        )
        self.rng = np.random.default_rng(config.seed)
        self.noise = OUNoise(
            (config.num_worlds, self.num_agents, self.action_dim),
            config.exploration.ou_theta,
            config.exploration.ou_sigma,
            self.rng,
        )
        self.safety: SafetyLayer | None = None
        self.safety_fit_mse: float | None = None
        self.episodes_done = 0
        self.env_steps = 0
        self.updates = 0
        self.steps_since_update = 0
        self.wall_time_s = 0.0
        self.noise_scale = config.exploration.init_noise_scale
        self.rows: list[dict[str, float]] = []
        self.window = _Window()
        self.columns = layout.metric_columns(self.num_agents)

    # ----- construction -------------------------------------------------------------------------

    @classmethod
    def start(
        cls,
        config: TrainConfig,
        make_env: EnvFactory,
        run_dir: Path,
        config_name: str,
        demonstrator: Demonstrator | None = None,
    ) -> "Trainer":
        """A new run; ``config_name`` is how the model records the config that made it."""
        trainer = cls(config, make_env, run_dir, config_name, demonstrator)
        trainer.run_dir.mkdir(parents=True, exist_ok=True)
        (trainer.run_dir / layout.CONFIG_FILE).write_text(dump_yaml(config), encoding="utf-8")
        layout.write_metrics(trainer.run_dir, trainer.columns, [])
        return trainer

    @classmethod
    def resume(
        cls,
        config: TrainConfig,
        make_env: EnvFactory,
        run_dir: Path,
        demonstrator: Demonstrator | None = None,
    ) -> "Trainer":
        state = layout.load_resume_state(run_dir)
        trainer = cls(config, make_env, run_dir, state["config_name"], demonstrator)
        trainer.maddpg.load_state_dict(state["maddpg"])
        trainer.buffer.load_state_dict(state["buffer"])
        trainer.rng.bit_generator.state = state["rng"]
        if state["safety"] is not None:
            trainer.safety = SafetyLayer.from_dict(state["safety"])
            trainer.safety_fit_mse = state["safety_fit_mse"]
        for name in ("episodes_done", "env_steps", "updates", "steps_since_update", "wall_time_s", "rows"):
            setattr(trainer, name, state[name])
        trainer.window.load(state["window"])
        layout.write_metrics(trainer.run_dir, trainer.columns, trainer.rows)
        return trainer

    # ----- the loop -----------------------------------------------------------------------------

    def run(self, show_progress: bool = False, stop_after_episodes: int | None = None) -> TrainSummary:
        """Train to ``exploration.episodes`` (or stop, checkpointed, after ``stop_after_episodes``)."""
        started = time.monotonic()
        base_wall = self.wall_time_s
        total = self.config.exploration.episodes
        stop_at = total if stop_after_episodes is None else min(total, stop_after_episodes)
        if self.config.algorithm is Algorithm.SAFE_MADDPG and self.safety is None:
            self.safety, self.safety_fit_mse = self._train_safety_layer()
        recent: deque[tuple[bool, int]] = deque(maxlen=max(200, self.config.num_worlds))
        next_log = self._next_multiple(self.config.log_interval_episodes)
        next_checkpoint = self._next_multiple(self.config.checkpoint_interval_episodes)
        with tqdm(total=total, initial=self.episodes_done, unit="ep", disable=not show_progress) as bar:
            while self.episodes_done < stop_at:
                success, collisions = self._run_round()
                self.wall_time_s = base_wall + time.monotonic() - started
                recent.extend(zip(success.tolist(), collisions.tolist(), strict=True))
                bar.update(len(success))
                bar.set_postfix(
                    success=f"{np.mean([s for s, _ in recent]):.0%}",
                    coll_per_1k=f"{1000 * np.mean([c for _, c in recent]):.0f}",
                )
                if self.episodes_done >= next_log or self.episodes_done >= stop_at:
                    self._log_row()
                    next_log = self._next_multiple(self.config.log_interval_episodes)
                if self.episodes_done >= next_checkpoint or self.episodes_done >= stop_at:
                    self._checkpoint()
                    next_checkpoint = self._next_multiple(self.config.checkpoint_interval_episodes)
        return TrainSummary(
            self.run_dir, self.episodes_done, self.wall_time_s, self.rows[-1] if self.rows else {}
        )

    def _run_round(self) -> tuple[np.ndarray, np.ndarray]:
        """B episodes in parallel; returns their success flags and collision counts."""
        cfg = self.config
        env, b, n = self.env, cfg.num_worlds, self.num_agents
        scale = annealed_scale(
            self.episodes_done,
            cfg.exploration.exploration_episodes,
            cfg.exploration.init_noise_scale,
            cfg.exploration.final_noise_scale,
        )
        self.noise_scale = scale
        obs = env.reset(seed=TRAINING_SEED_BASE + int(self.rng.integers(TRAINING_SEED_BASE)))
        self.noise.reset()
        demonstrating = self.episodes_done < cfg.exploration.demonstration_episodes
        act = self.demonstrator if demonstrating and self.demonstrator is not None else self.maddpg.act
        rewards = np.zeros((b, n))
        collisions = np.zeros(b, dtype=np.int64)
        interventions = np.zeros(b, dtype=np.int64)
        infeasible = np.zeros(b, dtype=np.int64)
        min_sep = np.full(b, np.inf)
        reached = np.zeros((b, n), dtype=bool)
        for _ in range(env.episode_length):
            actions = np.clip(act(obs) + scale * self.noise.sample(), -1.0, 1.0).astype(np.float32)
            if self.safety is not None:
                correction = self.safety.correct(obs, env.constraint_values(), actions)
                actions = correction.actions
                interventions += correction.intervened.sum(axis=1)
                infeasible += correction.infeasible.sum(axis=1)
            result = env.step(actions)
            self.buffer.add(obs, actions, result.rewards, result.obs)
            obs = result.obs
            rewards += result.rewards
            collisions += result.collisions
            min_sep = np.minimum(min_sep, result.min_separation)
            reached = result.reached
            self.env_steps += 1
            self.steps_since_update += 1
            if (
                len(self.buffer) >= cfg.learner.warmup_transitions
                and self.steps_since_update >= cfg.learner.steps_per_update
            ):
                self.steps_since_update = 0
                for _ in range(cfg.learner.updates_per_round):
                    self._update()
        success = reached.all(axis=1)
        self.episodes_done += b
        demos = cfg.exploration.demonstration_episodes
        if demonstrating and self.episodes_done >= demos:
            for _ in range(cfg.exploration.imitation_updates):
                self.maddpg.imitate(self.buffer.sample(cfg.learner.batch_size, self.rng))
        episodes = self.window.episodes
        episodes["rewards"].extend(rewards.tolist())
        episodes["collisions"].extend(collisions.tolist())
        episodes["success"].extend(success.tolist())
        episodes["interventions"].extend(interventions.tolist())
        episodes["infeasible"].extend(infeasible.tolist())
        episodes["min_sep"].extend(min_sep.tolist())
        return success, collisions

    def _update(self) -> None:
        if isinstance(self.buffer, PrioritizedReplayBuffer):
            progress = self.episodes_done / self.config.exploration.episodes
            self.buffer.beta = self.config.per.beta_start + (1.0 - self.config.per.beta_start) * min(
                1.0, progress
            )
        batch = self.buffer.sample(self.config.learner.batch_size, self.rng)
        stats = self.maddpg.update(batch)
        self.buffer.update_priorities(batch.indices, stats.td_errors)
        self.updates += 1
        for key in self.window.updates:
            self.window.updates[key].append(getattr(stats, key))

    def _train_safety_layer(self) -> tuple[SafetyLayer, float]:
        """Algorithm 1 lines 1-17, on the training worlds themselves."""
        s = self.config.safety
        layer = SafetyLayer(
            self.num_agents,
            self.obs_dim,
            self.action_dim,
            s.hidden,
            s.inputs,
            s.learn_drift,
            s.partner_actions,
            s.margin,
            s.slack_penalty,
            seed=self.config.seed + 1,
            responsibility=s.responsibility,
            spec=self.env.spec,
            braking_decel=s.braking_decel,
        )
        data = collect_random_walks(
            self.env,
            s.random_walk_episodes,
            seed=TRAINING_SEED_BASE + self.config.seed,
            step=s.random_walk_step,
            horizon=s.horizon_steps,
        )
        mse = fit_safety_layer(layer, data, s.updates, s.batch_size, s.lr, seed=self.config.seed + 2)
        return layer, mse

    # ----- logging and checkpoints --------------------------------------------------------------

    def _next_multiple(self, interval: int) -> int:
        return (self.episodes_done // interval + 1) * interval

    def _log_row(self) -> None:
        episodes, updates = self.window.episodes, self.window.updates
        rewards = np.asarray(episodes["rewards"])
        count = len(rewards)

        def mean(values: list[Any]) -> float:
            return float(np.mean(values)) if values else float("nan")

        row: dict[str, float] = {
            "episodes": self.episodes_done,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "wall_time_s": self.wall_time_s,
            "noise_scale": self.noise_scale,
            "mean_reward": float(rewards.mean()),
            **{f"reward_agent_{i}": float(rewards[:, i].mean()) for i in range(self.num_agents)},
            "collisions_per_episode": mean(episodes["collisions"]),
            "collisions_per_1000_episodes": 1000.0 * sum(episodes["collisions"]) / count,
            "success_rate": mean(episodes["success"]),
            "interventions_per_episode": mean(episodes["interventions"]),
            "infeasible_per_episode": mean(episodes["infeasible"]),
            "min_separation": float(np.min(episodes["min_sep"])),
            **{key: mean(values) for key, values in updates.items()},
        }
        self.rows.append(row)
        self.window = _Window()
        layout.write_metrics(self.run_dir, self.columns, self.rows)

    def model_checkpoint(self) -> Checkpoint:
        return Checkpoint(
            algorithm=self.config.algorithm.value,
            spec=self.env.spec,
            config=to_mapping(self.config),
            actors=self.maddpg.actor_state_dicts(),
            actor_hidden=self.config.learner.hidden,
            safety=None if self.safety is None else self.safety.to_dict(),
            info={
                "episodes": self.episodes_done,
                "env_steps": self.env_steps,
                "updates": self.updates,
                "wall_time_s": round(self.wall_time_s, 3),
                "safety_fit_mse": self.safety_fit_mse,
                "config_name": self.config_name,
            },
        )

    def _checkpoint(self) -> None:
        save_checkpoint(self.run_dir / layout.MODEL_FILE, self.model_checkpoint())
        state = {
            "format": RESUME_FORMAT,
            "config_name": self.config_name,
            "maddpg": self.maddpg.state_dict(),
            "buffer": self.buffer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "safety": None if self.safety is None else self.safety.to_dict(),
            "safety_fit_mse": self.safety_fit_mse,
            "episodes_done": self.episodes_done,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "steps_since_update": self.steps_since_update,
            "wall_time_s": self.wall_time_s,
            "rows": self.rows,
            "window": self.window.state(),
        }
        layout.save_resume_state(self.run_dir, state)
