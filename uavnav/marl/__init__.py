"""Multi-agent learning: MADDPG, PER-MADDPG, the safety layer and Safe-MADDPG."""
