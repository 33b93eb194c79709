# The thesis's own settings (Tables 5.3 and 5.4), which are the schema defaults: one world, an update
# every 100 steps, lr 0.01, tau 0.01, hidden 64 (tanh), buffer 1e6, batch 1024, 25 000 exploration
# episodes with OU noise 0.4 -> 0.0. Slow to learn; the shipped models use the tuned preset instead
# (configs/train/particle-n3-maddpg.yaml and siblings). See docs/results-particle.md.
algorithm: maddpg
world: particle
env: {num_agents: 3}
