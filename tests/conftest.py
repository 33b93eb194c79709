"""Test-session settings shared by every test module."""

import torch

# The networks are tiny: one thread is fastest, and a second thread on a loaded 2-core machine
# makes every update an order of magnitude slower (as the CLI commands do, uavnav.commands.*).
torch.set_num_threads(1)
