"""Safety layers with a hand-set model, for tests of the correction: every weight zero, so each
agent's network outputs its last-layer bias whatever it reads."""

import torch

from uavnav.marl.safety import SafetyLayer


def with_constant_output(layer: SafetyLayer, last_bias: torch.Tensor) -> SafetyLayer:
    """``layer`` with all weights and biases zeroed and the last bias set to ``last_bias``
    (broadcast over the agents: one row for all, or one row per agent)."""
    with torch.no_grad():
        for weight in layer.model.weights:
            weight.zero_()
        for bias in layer.model.biases:
            bias.zero_()
        layer.model.biases[-1][:] = last_bias
    return layer
