"""Per-agent MLPs evaluated for all N agents in one batched call.

MADDPG keeps one actor and one critic per agent (thesis Sec. 3.2.2). Looping over N small networks
in Python is slow, so :class:`AgentMLPs` stores the N networks' weights stacked as (N, in, out) and
evaluates them together with one ``einsum`` per layer; each agent's parameters still only ever see
its own gradients. Sizes follow thesis Sec. 5.6.1 (hidden width 64, two hidden layers).

With ``shared`` one network serves all N agents (parameter sharing, as in Gupta et al. 2017,
"Cooperative multi-agent control using deep reinforcement learning"): it is stored once and applied
to every agent's input, and its gradient is the sum over the agents.

A single agent's network can be exported as a plain ``nn.Sequential``-style ``state_dict``
(``"0.weight"`` with shape (out, in), ``"0.bias"``, ``"2.weight"``, ...) for the checkpoint format.
"""

import enum
import math

import torch
from torch import nn


class Activation(enum.Enum):
    TANH = "tanh"
    RELU = "relu"

    def apply(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(x) if self is Activation.TANH else torch.relu(x)


class AgentMLPs(nn.Module):
    """N independent MLPs ``in_dim -> hidden... -> out_dim``; input (..., N, in_dim) -> (..., N, out_dim).

    ``output_tanh`` squashes the output into (-1, 1) (the actors); ``final_init_scale`` draws the last
    layer's weights from U(-s, s), the small-output initialisation of DDPG (Lillicrap et al. 2016).
    """

    def __init__(
        self,
        num_agents: int,
        in_dim: int,
        hidden: tuple[int, ...],
        out_dim: int,
        activation: Activation,
        generator: torch.Generator,
        output_tanh: bool = False,
        final_init_scale: float | None = None,
        shared: bool = False,
    ) -> None:
        super().__init__()
        self.num_agents = num_agents
        self.shared = shared
        stored = 1 if shared else num_agents
        self.sizes = (in_dim, *hidden, out_dim)
        self.activation = activation
        self.output_tanh = output_tanh
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for layer, (fan_in, fan_out) in enumerate(zip(self.sizes[:-1], self.sizes[1:], strict=True)):
            last = layer == len(self.sizes) - 2
            bound = final_init_scale if last and final_init_scale is not None else 1.0 / math.sqrt(fan_in)
            weight = (torch.rand(stored, fan_in, fan_out, generator=generator) * 2 - 1) * bound
            bias = (torch.rand(stored, fan_out, generator=generator) * 2 - 1) * bound
            self.weights.append(nn.Parameter(weight))
            self.biases.append(nn.Parameter(bias))

    def pre_activation(self, x: torch.Tensor) -> torch.Tensor:
        """The last layer's output before any squashing (used for the actor's output regulariser)."""
        n = self.num_agents
        for layer, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.einsum("...ni,nio->...no", x, weight.expand(n, -1, -1)) + bias.expand(n, -1)
            if layer < len(self.weights) - 1:
                x = self.activation.apply(x)
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.pre_activation(x)
        return torch.tanh(out) if self.output_tanh else out

    def agent_state_dict(self, agent: int) -> dict[str, torch.Tensor]:
        """Agent ``agent``'s network as an ``nn.Sequential(Linear, act, Linear, act, ...)`` state dict."""
        if not 0 <= agent < self.num_agents:
            raise IndexError(f"agent {agent} of {self.num_agents}")
        stored = 0 if self.shared else agent
        state = {}
        for layer, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            state[f"{2 * layer}.weight"] = weight[stored].detach().T.contiguous().clone()
            state[f"{2 * layer}.bias"] = bias[stored].detach().clone()
        return state

    def load_agent_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        """Inverse of :meth:`agent_state_dict` for every agent at once (a shared network takes the
        first, which must then equal the others)."""
        if len(states) != self.num_agents:
            raise ValueError(f"expected {self.num_agents} agent state dicts, got {len(states)}")
        if self.shared:
            if any(not torch.equal(s[k], states[0][k]) for s in states[1:] for k in states[0]):
                raise ValueError("a shared network needs identical agent state dicts")
            states = states[:1]
        with torch.no_grad():
            for layer, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
                weight.copy_(torch.stack([s[f"{2 * layer}.weight"].T for s in states]))
                bias.copy_(torch.stack([s[f"{2 * layer}.bias"] for s in states]))


def hidden_sizes_of(state: dict[str, torch.Tensor]) -> tuple[int, tuple[int, ...], int]:
    """(in_dim, hidden sizes, out_dim) of an exported agent state dict."""
    weights = [state[f"{2 * i}.weight"] for i in range(len(state) // 2)]
    return weights[0].shape[1], tuple(w.shape[0] for w in weights[:-1]), weights[-1].shape[0]


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """theta' <- tau theta + (1 - tau) theta' (thesis Sec. 3.2.1)."""
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters(), strict=True):
            t.lerp_(s, tau)


def clip_grad_norm_per_agent(module: AgentMLPs, max_norm: float) -> None:
    """Clip each agent's gradient norm separately, so one agent's large gradient never shrinks another's."""
    grads = [p.grad for p in module.parameters() if p.grad is not None]
    if not grads:
        return
    squared = sum(g.reshape(g.shape[0], -1).pow(2).sum(dim=1) for g in grads)
    scale = (max_norm / (squared.sqrt() + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))
