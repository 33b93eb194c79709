"""MADDPG (Lowe et al. 2017; thesis Sec. 3.2.2): decentralized actors, centralized critics.

Actor i maps its own observation o_i to a_i = mu_i(o_i) in [-1, 1]^2. Critic i scores the joint
state-action Q_i(o_1..o_N, a_1..a_N). One :meth:`MADDPG.update` performs, for every agent at once
(the N networks are evaluated together, see :mod:`uavnav.marl.networks`), lines 29-37 of thesis
Algorithm 1:

- TD target  y_i = r_i + gamma Q'_i(o', mu'_1(o'_1), ..., mu'_N(o'_N));
- critic loss  mean_j w_j (y_i^j - Q_i(o^j, a^j))^2, with w the PER importance weights (ones for
  uniform replay);
- actor loss  -mean_j Q_i(o^j, a_1^j, .., mu_i(o_i^j), .., a_N^j) plus a small penalty on the
  actor's pre-tanh output, which keeps the tanh out of saturation (as in the reference MADDPG code);
- soft target updates with tau.

With ``shared_actor`` all agents act with one actor network (the agents are interchangeable and
each observation is the agent's own view), trained on the sum of the N critics' actor losses; the
critics stay per agent. An actor whose own critic gives it no useful gradient still learns from the
other agents' critics (docs/results-particle.md, N = 7).
"""

from typing import Any, NamedTuple

import numpy as np
import torch

from uavnav.marl.networks import Activation, AgentMLPs, clip_grad_norm_per_agent, soft_update
from uavnav.marl.replay import Batch


class MaddpgSettings(NamedTuple):
    actor_lr: float
    critic_lr: float
    tau: float
    gamma: float
    actor_hidden: tuple[int, ...]
    critic_hidden: tuple[int, ...]
    activation: Activation
    grad_clip: float
    action_penalty: float
    shared_actor: bool = False  # one actor network for all agents (parameter sharing)


class UpdateStats(NamedTuple):
    critic_loss: float
    actor_loss: float
    q_current: float  # mean Q_i(o, a) over the batch and agents
    q_target: float  # mean TD target y over the batch and agents
    td_errors: np.ndarray  # (S,) mean |y - Q| over agents, the PER priority signal


class MADDPG:
    def __init__(
        self, num_agents: int, obs_dim: int, action_dim: int, settings: MaddpgSettings, seed: int
    ) -> None:
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.settings = settings
        generator = torch.Generator().manual_seed(seed)
        critic_in = num_agents * (obs_dim + action_dim)

        def actor() -> AgentMLPs:
            return AgentMLPs(
                num_agents,
                obs_dim,
                settings.actor_hidden,
                action_dim,
                settings.activation,
                generator,
                output_tanh=True,
                final_init_scale=3e-3,
                shared=settings.shared_actor,
            )

        def critic() -> AgentMLPs:
            return AgentMLPs(num_agents, critic_in, settings.critic_hidden, 1, settings.activation, generator)

        self.actor, self.critic = actor(), critic()
        self.target_actor, self.target_critic = actor(), critic()
        self.target_actor.load_state_dict(self.actor.state_dict())
        self.target_critic.load_state_dict(self.critic.state_dict())
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=settings.actor_lr)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=settings.critic_lr)
        self._eye = torch.eye(num_agents, dtype=torch.bool)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions (..., N, action_dim) for observations (..., N, obs_dim)."""
        return self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    def _joint(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Critic input (S, N, N (obs + act)) where every critic sees the same joint (o, a)."""
        joint = torch.cat([obs.flatten(1), actions.flatten(1)], dim=1)
        return joint.unsqueeze(1).expand(-1, self.num_agents, -1)

    def update(self, batch: Batch) -> UpdateStats:
        s = self.settings
        obs = torch.as_tensor(batch.obs)
        actions = torch.as_tensor(batch.actions)
        rewards = torch.as_tensor(batch.rewards)
        next_obs = torch.as_tensor(batch.next_obs)
        weights = torch.as_tensor(batch.weights).unsqueeze(1)

        with torch.no_grad():
            next_actions = self.target_actor(next_obs)
            next_q = self.target_critic(self._joint(next_obs, next_actions)).squeeze(-1)
            target = rewards + s.gamma * next_q
        q = self.critic(self._joint(obs, actions)).squeeze(-1)
        td = target - q
        critic_loss = (weights * td.pow(2)).mean(dim=0).sum()
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        clip_grad_norm_per_agent(self.critic, s.grad_clip)
        self.critic_optimizer.step()

        pre = self.actor.pre_activation(obs)
        own = torch.tanh(pre)
        # for critic i, slot i holds mu_i(o_i) and every other slot the replayed action a_j
        mixed = torch.where(self._eye[None, :, :, None], own[:, None], actions[:, None])
        critic_input = torch.cat(
            [obs.flatten(1).unsqueeze(1).expand(-1, self.num_agents, -1), mixed.flatten(2)], dim=2
        )
        actor_q = self.critic(critic_input).squeeze(-1)
        actor_loss = -actor_q.mean(dim=0).sum() + s.action_penalty * pre.pow(2).mean(dim=(0, 2)).sum()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        clip_grad_norm_per_agent(self.actor, s.grad_clip)
        self.actor_optimizer.step()

        soft_update(self.target_actor, self.actor, s.tau)
        soft_update(self.target_critic, self.critic, s.tau)
        n = self.num_agents
        return UpdateStats(
            critic_loss=critic_loss.item() / n,
            actor_loss=actor_loss.item() / n,
            q_current=q.mean().item(),
            q_target=target.mean().item(),
            td_errors=td.detach().abs().mean(dim=1).numpy(),
        )

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "target_actor": self.target_actor.state_dict(),
            "target_critic": self.target_critic.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.target_actor.load_state_dict(state["target_actor"])
        self.target_critic.load_state_dict(state["target_critic"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])

    def imitate(self, batch: Batch) -> float:
        """One behaviour-cloning step: regress mu_i(o_i) on the replayed a_i (demonstrations, as a
        warm start before the actor-critic updates take over); the target actors follow at once."""
        loss = (self.actor(torch.as_tensor(batch.obs)) - torch.as_tensor(batch.actions)).pow(2).mean()
        self.actor_optimizer.zero_grad()
        loss.backward()
        clip_grad_norm_per_agent(self.actor, self.settings.grad_clip)
        self.actor_optimizer.step()
        self.target_actor.load_state_dict(self.actor.state_dict())
        return loss.item()

    def actor_state_dicts(self) -> list[dict[str, torch.Tensor]]:
        return [self.actor.agent_state_dict(i) for i in range(self.num_agents)]
