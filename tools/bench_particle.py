"""Benchmark the particle world against mpe2's simple_spread, and the MADDPG learner at batch 1024.

Issue 3 "Performance": env steps per second for N = 3, 5, 7 with B = 1 and B = 64 worlds, measured in
one run side by side with ``mpe2.simple_spread_v4`` through its PettingZoo parallel API (continuous
actions, 60-step episodes, resets included on both sides, random actions drawn before timing).
Targets: >= 5x mpe2 steps/s at B = 1, and >= 50x mpe2 agent-steps/s at B = 64 (mpe2 has no batched
mode, so its single world is the reference for both). Each figure is the best of ``--repeats``
timed windows of ``--seconds``; mpe2 and the particle world are timed alternately so a busy machine
slows both alike. Also reported: the particle world through :mod:`uavnav.envs.pettingzoo_env` (the
same API as mpe2), and learner updates per second at batch 1024 (one update = every agent's critic
and actor step and the soft target updates) of ``uavnav.marl.maddpg.MADDPG`` when it is importable,
and of a textbook per-agent-loop MADDPG defined here as a reference, both with the thesis sizes
(Sec. 5.6.1 / Table 5.3: two hidden layers of 64, lr 0.01, tau 0.01).

Usage: ``python tools/bench_particle.py [--json] [--seconds S] [--repeats R] [--torch-threads T]``
"""

import argparse
import json
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from uavnav.contract import particle_obs_dim
from uavnav.envs.particle import ParticleEnv, ParticleWorldConfig
from uavnav.envs.pettingzoo_env import PettingZooParallelEnv

AGENT_COUNTS = (3, 5, 7)
BATCHED_WORLDS = 64
EPISODE_LENGTH = 60
LEARNER_BATCH = 1024
HIDDEN = 64
ACTION_POOL = 128  # distinct pre-drawn random actions cycled through during timing


def _rate(run_steps: Callable[[int], None], seconds: float) -> float:
    """Steps per second of ``run_steps(k)`` (k steps at a time) over a window of about ``seconds``."""
    run_steps(10)  # warm up
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        run_steps(100)
        steps += 100
    return steps / elapsed


def _pettingzoo_stepper(env: Any, seed: int, low: float) -> Callable[[int], None]:
    """Steps of a PettingZoo ParallelEnv with random actions in [low, 1], resetting after each episode."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pool = [
        {
            agent: rng.uniform(low, 1.0, size=env.action_space(agent).shape).astype(np.float32)
            for agent in env.possible_agents
        }
        for _ in range(ACTION_POOL)
    ]
    counter = [0]

    def run(k: int) -> None:
        for _ in range(k):
            if not env.agents:
                env.reset()
            env.step(pool[counter[0] % ACTION_POOL])
            counter[0] += 1

    return run


def _mpe2_stepper(num_agents: int, seed: int) -> Callable[[int], None]:
    """mpe2's simple_spread; a continuous action is 5 values in [0, 1] (no-op and four thrusts)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mpe2 import simple_spread_v4

    env = simple_spread_v4.parallel_env(N=num_agents, max_cycles=EPISODE_LENGTH, continuous_actions=True)
    return _pettingzoo_stepper(env, seed, low=0.0)


def _particle_stepper(num_agents: int, num_worlds: int, seed: int) -> Callable[[int], None]:
    env = ParticleEnv(ParticleWorldConfig(num_agents=num_agents, episode_length=EPISODE_LENGTH), num_worlds)
    env.reset(seed)
    rng = np.random.default_rng(seed)
    pool = rng.uniform(-1.0, 1.0, size=(ACTION_POOL, num_worlds, num_agents, 2))
    counter = [0, seed]

    def run(k: int) -> None:
        for _ in range(k):
            if env.steps_taken >= EPISODE_LENGTH:
                counter[1] += 1
                env.reset(counter[1])
            env.step(pool[counter[0] % ACTION_POOL])
            counter[0] += 1

    return run


def _wrapped_particle_stepper(num_agents: int, seed: int) -> Callable[[int], None]:
    config = ParticleWorldConfig(num_agents=num_agents, episode_length=EPISODE_LENGTH)
    return _pettingzoo_stepper(PettingZooParallelEnv(ParticleEnv(config), seed=seed), seed, low=-1.0)


class _PlainMaddpg:
    """A textbook MADDPG learner: one actor and one critic ``nn.Sequential`` per agent, looped over."""

    def __init__(self, num_agents: int, obs_dim: int) -> None:
        joint = num_agents * (obs_dim + 2)

        def mlp(inputs: int, outputs: int, squash: bool) -> nn.Sequential:
            layers = [nn.Linear(inputs, HIDDEN), nn.Tanh(), nn.Linear(HIDDEN, HIDDEN), nn.Tanh()]
            return nn.Sequential(*layers, nn.Linear(HIDDEN, outputs), *([nn.Tanh()] if squash else []))

        def actors() -> nn.ModuleList:
            return nn.ModuleList(mlp(obs_dim, 2, squash=True) for _ in range(num_agents))

        def critics() -> nn.ModuleList:
            return nn.ModuleList(mlp(joint, 1, squash=False) for _ in range(num_agents))

        self.actors, self.critics = actors(), critics()
        self.target_actors, self.target_critics = actors(), critics()
        self.target_actors.load_state_dict(self.actors.state_dict())
        self.target_critics.load_state_dict(self.critics.state_dict())
        self.actor_optimizer = torch.optim.Adam(self.actors.parameters(), lr=0.01)
        self.critic_optimizer = torch.optim.Adam(self.critics.parameters(), lr=0.01)

    def update(
        self, obs: torch.Tensor, actions: torch.Tensor, rewards: torch.Tensor, next_obs: torch.Tensor
    ) -> None:
        n = len(self.actors)
        with torch.no_grad():
            next_actions = torch.stack([self.target_actors[i](next_obs[:, i]) for i in range(n)], dim=1)
            next_joint = torch.cat([next_obs.flatten(1), next_actions.flatten(1)], dim=1)
            targets = [
                rewards[:, i] + 0.95 * self.target_critics[i](next_joint).squeeze(-1) for i in range(n)
            ]
        joint = torch.cat([obs.flatten(1), actions.flatten(1)], dim=1)
        critic_loss = torch.stack(
            [(self.critics[i](joint).squeeze(-1) - targets[i]).pow(2).mean() for i in range(n)]
        ).sum()
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        actor_terms = []
        for i in range(n):
            mixed = actions.clone()
            mixed[:, i] = self.actors[i](obs[:, i])
            actor_terms.append(-self.critics[i](torch.cat([obs.flatten(1), mixed.flatten(1)], dim=1)).mean())
        actor_loss = torch.stack(actor_terms).sum()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()
        with torch.no_grad():
            for target, source in ((self.target_actors, self.actors), (self.target_critics, self.critics)):
                for t, s in zip(target.parameters(), source.parameters(), strict=True):
                    t.lerp_(s, 0.01)


def _learner_batch(num_agents: int, seed: int) -> dict[str, np.ndarray]:
    """A batch of 1024 joint transitions shaped like the replay's (values do not matter for speed)."""
    obs_dim = particle_obs_dim(num_agents)
    rng = np.random.default_rng(seed)
    shapes = {"obs": (obs_dim,), "actions": (2,), "next_obs": (obs_dim,), "rewards": ()}
    return {
        key: rng.uniform(-1, 1, size=(LEARNER_BATCH, num_agents, *shape)).astype(np.float32)
        for key, shape in shapes.items()
    }


def _plain_learner_stepper(num_agents: int, seed: int) -> Callable[[int], None]:
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        learner = _PlainMaddpg(num_agents, particle_obs_dim(num_agents))
    data = {key: torch.as_tensor(value) for key, value in _learner_batch(num_agents, seed).items()}

    def run(k: int) -> None:
        for _ in range(k):
            learner.update(data["obs"], data["actions"], data["rewards"], data["next_obs"])

    return run


def _uavnav_learner_stepper(num_agents: int, seed: int) -> Callable[[int], None] | None:
    """``uavnav.marl.maddpg.MADDPG.update`` with the thesis settings, or None if it is not there."""
    try:
        from uavnav.marl.maddpg import MADDPG, MaddpgSettings
        from uavnav.marl.networks import Activation
        from uavnav.marl.replay import Batch
    except ImportError:
        return None
    settings = MaddpgSettings(
        actor_lr=0.01,
        critic_lr=0.01,
        tau=0.01,
        gamma=0.95,
        actor_hidden=(HIDDEN, HIDDEN),
        critic_hidden=(HIDDEN, HIDDEN),
        activation=Activation.TANH,
        grad_clip=0.5,
        action_penalty=1e-3,
    )
    learner = MADDPG(num_agents, particle_obs_dim(num_agents), 2, settings, seed)
    data = _learner_batch(num_agents, seed)
    batch = Batch(
        obs=data["obs"],
        actions=data["actions"],
        rewards=data["rewards"],
        next_obs=data["next_obs"],
        weights=np.ones(LEARNER_BATCH, dtype=np.float32),
        indices=np.arange(LEARNER_BATCH),
    )

    def run(k: int) -> None:
        for _ in range(k):
            learner.update(batch)

    return run


def measure(num_agents: int, seconds: float, repeats: int, seed: int) -> dict[str, Any]:
    steppers = {
        "mpe2": _mpe2_stepper(num_agents, seed),
        "b1": _particle_stepper(num_agents, 1, seed),
        "b64": _particle_stepper(num_agents, BATCHED_WORLDS, seed),
        "pettingzoo": _wrapped_particle_stepper(num_agents, seed),
    }
    best = dict.fromkeys(steppers, 0.0)
    for _ in range(repeats):  # alternate, so load from other processes hits every contender
        for name, stepper in steppers.items():
            best[name] = max(best[name], _rate(stepper, seconds))
    plain_updates = max(
        _updates_rate(_plain_learner_stepper(num_agents, seed), seconds) for _ in range(repeats)
    )
    uavnav_learner = _uavnav_learner_stepper(num_agents, seed)
    uavnav_updates = (
        None
        if uavnav_learner is None
        else max(_updates_rate(uavnav_learner, seconds) for _ in range(repeats))
    )
    mpe2_agent_steps = best["mpe2"] * num_agents
    b64_agent_steps = best["b64"] * BATCHED_WORLDS * num_agents
    return {
        "speedup_vs_mpe2_b1": best["b1"] / best["mpe2"],
        "speedup_vs_mpe2_b64": b64_agent_steps / mpe2_agent_steps,
        "mpe2_steps_per_s": best["mpe2"],
        "mpe2_agent_steps_per_s": mpe2_agent_steps,
        "particle_b1_steps_per_s": best["b1"],
        "particle_b64_steps_per_s": best["b64"],
        "particle_b64_world_steps_per_s": best["b64"] * BATCHED_WORLDS,
        "particle_b64_agent_steps_per_s": b64_agent_steps,
        "particle_pettingzoo_steps_per_s": best["pettingzoo"],
        "speedup_vs_mpe2_pettingzoo": best["pettingzoo"] / best["mpe2"],
        "learner_updates_per_s_batch1024": plain_updates if uavnav_updates is None else uavnav_updates,
        "learner": "plain" if uavnav_updates is None else "uavnav.marl",
        "uavnav_marl_updates_per_s_batch1024": uavnav_updates,
        "plain_updates_per_s_batch1024": plain_updates,
    }


def _updates_rate(run_updates: Callable[[int], None], seconds: float) -> float:
    run_updates(2)  # warm up
    updates, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        run_updates(1)
        updates += 1
    return updates / elapsed


def _table(results: dict[str, dict[str, Any]], settings: dict[str, Any]) -> str:
    columns = (
        ("N", 2, lambda key, r: key[1:]),
        ("mpe2 steps/s", 12, lambda key, r: f"{r['mpe2_steps_per_s']:.0f}"),
        ("B=1 steps/s", 11, lambda key, r: f"{r['particle_b1_steps_per_s']:.0f}"),
        ("x mpe2", 6, lambda key, r: f"{r['speedup_vs_mpe2_b1']:.1f}"),
        ("B=64 agent-steps/s", 18, lambda key, r: f"{r['particle_b64_agent_steps_per_s']:.0f}"),
        ("x mpe2", 6, lambda key, r: f"{r['speedup_vs_mpe2_b64']:.1f}"),
        ("PZ wrapper steps/s", 18, lambda key, r: f"{r['particle_pettingzoo_steps_per_s']:.0f}"),
        ("x mpe2", 6, lambda key, r: f"{r['speedup_vs_mpe2_pettingzoo']:.1f}"),
        ("uavnav.marl upd/s", 17, lambda key, r: _maybe(r["uavnav_marl_updates_per_s_batch1024"])),
        ("plain upd/s", 11, lambda key, r: f"{r['plain_updates_per_s_batch1024']:.1f}"),
    )
    header = "  ".join(f"{title:>{width}}" for title, width, _ in columns)
    lines = [header, "-" * len(header)]
    for key, r in results.items():
        lines.append("  ".join(f"{cell(key, r):>{width}}" for _, width, cell in columns))
    lines.append(
        f"learner updates at batch {settings['learner_batch']}, torch threads {settings['torch_threads']}; "
        f"best of {settings['repeats']} x {settings['seconds']} s windows; "
        "targets: B=1 >= 5x mpe2 steps/s, B=64 >= 50x mpe2 agent-steps/s"
    )
    return "\n".join(lines)


def _maybe(value: float | None) -> str:
    return "absent" if value is None else f"{value:.1f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--seconds", type=float, default=1.0, help="length of one timed window (s)")
    parser.add_argument("--repeats", type=int, default=3, help="timed windows per figure; the best counts")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads for the learner")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.seconds <= 0 or args.repeats < 1 or args.torch_threads < 1:
        parser.error("--seconds must be > 0, --repeats and --torch-threads >= 1")
    torch.set_num_threads(args.torch_threads)
    results = {f"n{n}": measure(n, args.seconds, args.repeats, args.seed) for n in AGENT_COUNTS}
    settings = {
        "seconds": args.seconds,
        "repeats": args.repeats,
        "torch_threads": args.torch_threads,
        "worlds_batched": BATCHED_WORLDS,
        "episode_length": EPISODE_LENGTH,
        "learner_batch": LEARNER_BATCH,
    }
    if args.json:
        print(json.dumps({**results, "settings": settings}))
    else:
        print(_table(results, settings))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
