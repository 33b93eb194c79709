# Tuned preset (not the thesis defaults, which are the schema defaults): 32 parallel worlds,
# smaller learning rates, ReLU networks. The safety layer reads all observations, learns the drift
# and the partner's action term, with a 0.1 margin. Three N=7 departures from the N=3/5 configs
# (the world is unchanged), see docs/results-particle.md "Safe-MADDPG at N = 7": one actor shared
# by the seven agents (with seven actors one of them never learned to reach its target, in every
# run), two learner updates per vectorised step, and responsibility 0.5 (each agent of a closing
# pair removes half of the pair's predicted violation; with 1 both overshoot, and pairs held each
# other off short of their targets).
algorithm: safe-maddpg
world: particle
env: {num_agents: 7}
seed: 1
num_worlds: 32
learner:
  actor_lr: 0.001
  critic_lr: 0.001
  tau: 0.01
  gamma: 0.95
  hidden: [64, 64]
  activation: relu
  batch_size: 512
  buffer_size: 300000
  steps_per_update: 1
  updates_per_round: 2
  shared_actor: true
  warmup_transitions: 4096
exploration:
  episodes: 14400
  exploration_episodes: 8000
  init_noise_scale: 0.4
  final_noise_scale: 0.0
safety:
  random_walk_episodes: 2560
  random_walk_step: 0.3
  updates: 10000
  batch_size: 512
  hidden: [128, 128]
  inputs: all_observations
  learn_drift: true
  partner_actions: true
  margin: 0.1
  responsibility: 0.5
log_interval_episodes: 320
checkpoint_interval_episodes: 1600
