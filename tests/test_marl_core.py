"""MADDPG's parts: per-agent networks, OU noise schedule, replay buffers, and one learner update."""

import numpy as np
import pytest
import torch

from uavnav.marl.maddpg import MADDPG, MaddpgSettings
from uavnav.marl.networks import Activation, AgentMLPs, clip_grad_norm_per_agent, soft_update
from uavnav.marl.noise import OUNoise, annealed_scale
from uavnav.marl.replay import PrioritizedReplayBuffer, ReplayBuffer

SETTINGS = MaddpgSettings(
    actor_lr=1e-3,
    critic_lr=1e-3,
    tau=0.01,
    gamma=0.95,
    actor_hidden=(64, 64),
    critic_hidden=(64, 64),
    activation=Activation.RELU,
    grad_clip=0.5,
    action_penalty=1e-3,
)


def test_stacked_networks_equal_separate_sequentials() -> None:
    nets = AgentMLPs(3, 10, (64, 64), 2, Activation.TANH, torch.Generator().manual_seed(0), output_tanh=True)
    x = torch.randn(7, 3, 10)
    out = nets(x)
    for i in range(3):
        seq = torch.nn.Sequential(
            torch.nn.Linear(10, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, 2),
        )
        seq.load_state_dict(nets.agent_state_dict(i))
        torch.testing.assert_close(torch.tanh(seq(x[:, i])), out[:, i])
    copy = AgentMLPs(3, 10, (64, 64), 2, Activation.TANH, torch.Generator().manual_seed(9), output_tanh=True)
    copy.load_agent_state_dicts([nets.agent_state_dict(i) for i in range(3)])
    torch.testing.assert_close(copy(x), out)


def test_gradients_and_clipping_stay_per_agent() -> None:
    nets = AgentMLPs(2, 4, (8,), 1, Activation.RELU, torch.Generator().manual_seed(1))
    loss = 1000.0 * nets(torch.randn(16, 2, 4))[:, 0].sum()  # only agent 0 in the loss
    loss.backward()
    assert all(p.grad[1].abs().max() == 0 for p in nets.parameters())
    clip_grad_norm_per_agent(nets, 0.5)
    norm0 = torch.sqrt(sum(p.grad[0].pow(2).sum() for p in nets.parameters()))
    assert torch.isclose(norm0, torch.tensor(0.5), atol=1e-4)


def test_soft_update_moves_by_tau() -> None:
    a = AgentMLPs(1, 2, (3,), 1, Activation.RELU, torch.Generator().manual_seed(1))
    b = AgentMLPs(1, 2, (3,), 1, Activation.RELU, torch.Generator().manual_seed(2))
    before = [p.clone() for p in b.parameters()]
    soft_update(b, a, 0.1)
    for new, old, src in zip(b.parameters(), before, a.parameters(), strict=True):
        torch.testing.assert_close(new, 0.9 * old + 0.1 * src)


def test_noise_scale_anneals_linearly_then_holds() -> None:
    assert annealed_scale(0, 100, 0.4, 0.0) == 0.4
    assert np.isclose(annealed_scale(50, 100, 0.4, 0.0), 0.2)
    assert annealed_scale(100, 100, 0.4, 0.1) == 0.1
    assert annealed_scale(500, 100, 0.4, 0.1) == 0.1


def test_ou_noise_is_seeded_and_mean_reverting() -> None:
    a = OUNoise((2, 3, 2), 0.15, 0.2, np.random.default_rng(4))
    b = OUNoise((2, 3, 2), 0.15, 0.2, np.random.default_rng(4))
    np.testing.assert_array_equal(a.sample(), b.sample())
    a.state[:] = 5.0
    a.sigma = 0.0
    assert np.allclose(a.sample(), 5.0 * 0.85)
    a.reset()
    assert np.all(a.state == 0.0)


def fill(buffer: ReplayBuffer, count: int) -> None:
    rng = np.random.default_rng(0)
    for _ in range(count // 8):
        obs = rng.normal(size=(8, 3, 10)).astype(np.float32)
        buffer.add(obs, rng.uniform(-1, 1, (8, 3, 2)), rng.normal(size=(8, 3)), obs + 0.1)


def test_ring_buffer_wraps_and_round_trips() -> None:
    buffer = ReplayBuffer(20, 3, 10, 2)
    fill(buffer, 32)
    assert len(buffer) == 20 and buffer.cursor == 12
    batch = buffer.sample(5, np.random.default_rng(1))
    assert (
        batch.obs.shape == (5, 3, 10) and batch.actions.shape == (5, 3, 2) and batch.rewards.shape == (5, 3)
    )
    assert np.all(batch.weights == 1.0)
    copy = ReplayBuffer(20, 3, 10, 2)
    copy.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(copy.obs, buffer.obs)
    assert (copy.cursor, len(copy)) == (buffer.cursor, len(buffer))


def test_prioritized_replay_prefers_large_td_errors_and_weights_them_down() -> None:
    buffer = PrioritizedReplayBuffer(64, 3, 10, 2, alpha=1.0, epsilon=1e-6)
    fill(buffer, 64)
    td = np.full(64, 0.01)
    td[7] = 10.0
    buffer.update_priorities(np.arange(64), td)
    buffer.beta = 1.0
    batch = buffer.sample(256, np.random.default_rng(2))
    share = np.mean(batch.indices == 7)
    assert share > 0.9
    assert batch.weights[batch.indices == 7].max() < batch.weights.max()
    assert np.isclose(batch.weights.max(), 1.0)
    copy = PrioritizedReplayBuffer(64, 3, 10, 2, alpha=1.0, epsilon=1e-6)
    copy.load_state_dict(buffer.state_dict())
    assert np.isclose(copy.tree.total, buffer.tree.total)


def test_new_transitions_enter_with_the_largest_priority() -> None:
    buffer = PrioritizedReplayBuffer(16, 3, 10, 2, alpha=0.6, epsilon=1e-6)
    fill(buffer, 8)
    buffer.update_priorities(np.arange(8), np.linspace(0, 3, 8))
    fill(buffer, 8)
    assert np.isclose(buffer.tree.get(np.array([8]))[0], buffer.max_priority**0.6)


def test_critic_learns_the_reward_of_a_one_step_world() -> None:
    """gamma = 0 makes Q_i(o, a) = r_i: the critic loss must fall, and the actor must climb Q."""
    agent = MADDPG(2, 4, 2, SETTINGS._replace(gamma=0.0, critic_lr=3e-3, actor_lr=3e-3), seed=0)
    rng = np.random.default_rng(0)
    buffer = ReplayBuffer(4096, 2, 4, 2)
    obs = rng.normal(size=(4096, 2, 4)).astype(np.float32)
    actions = rng.uniform(-1, 1, size=(4096, 2, 2)).astype(np.float32)
    rewards = -np.sum((actions - 0.5) ** 2, axis=2)  # best action is (0.5, 0.5) for both agents
    buffer.add(obs, actions, rewards, obs)
    first = agent.update(buffer.sample(256, rng))
    for _ in range(600):
        last = agent.update(buffer.sample(256, rng))
    assert last.critic_loss < 0.2 * first.critic_loss
    assert last.td_errors.shape == (256,)
    learned = agent.act(obs[:100])
    assert np.all(np.abs(learned.mean(axis=0) - 0.5) < 0.2)


def test_a_shared_network_is_one_network_for_every_agent() -> None:
    nets = AgentMLPs(3, 4, (8,), 2, Activation.RELU, torch.Generator().manual_seed(3), shared=True)
    x = torch.randn(5, 1, 4).expand(5, 3, 4)  # the same input for every agent
    out = nets(x)
    torch.testing.assert_close(out[:, 1], out[:, 0])
    torch.testing.assert_close(out[:, 2], out[:, 0])
    exported = [nets.agent_state_dict(i) for i in range(3)]
    separate = AgentMLPs(3, 4, (8,), 2, Activation.RELU, torch.Generator().manual_seed(4))
    separate.load_agent_state_dicts(exported)  # the checkpoint format does not change
    torch.testing.assert_close(separate(x), out)
    (nets(torch.randn(5, 3, 4))[:, 2]).sum().backward()  # agent 2's loss alone reaches the weights
    assert all(p.grad.abs().max() > 0 for p in nets.parameters())
    different = [exported[0], exported[1], separate.agent_state_dict(0)]
    different[2] = {k: v + 1.0 for k, v in different[2].items()}
    with pytest.raises(ValueError, match="identical"):
        nets.load_agent_state_dicts(different)


def test_a_shared_actor_learns_from_another_agents_critic() -> None:
    """Only agent 0 is rewarded (for a = (0.5, 0.5)); agent 1's critic sees a constant 0. A shared
    actor moves agent 1 to 0.5 as well; with separate actors agent 1 only drifts on critic noise."""
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(4096, 2, 4)).astype(np.float32)
    actions = rng.uniform(-1, 1, size=(4096, 2, 2)).astype(np.float32)
    rewards = np.stack([-np.sum((actions[:, 0] - 0.5) ** 2, axis=1), np.zeros(4096)], axis=1)
    buffer = ReplayBuffer(4096, 2, 4, 2)
    buffer.add(obs, actions, rewards, obs)
    learned = {}
    for shared in (False, True):
        settings = SETTINGS._replace(gamma=0.0, critic_lr=3e-3, actor_lr=3e-3, shared_actor=shared)
        agent = MADDPG(2, 4, 2, settings, seed=0)
        for _ in range(600):
            agent.update(buffer.sample(256, rng))
        learned[shared] = agent.act(obs[:100]).mean(axis=0)
    assert np.all(np.abs(learned[True] - 0.5) < 0.2)  # both agents
    assert np.all(np.abs(learned[False][0] - 0.5) < 0.2)
    assert np.linalg.norm(learned[False][1] - 0.5) > 0.3
