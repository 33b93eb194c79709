# MADDPG (no safety layer) in the 3D JSBSim fleet world, N = 3 (issue 6): the world, learner and
# exploration settings of fleet-n3-safe-maddpg without its safety layer, so that the two compare
# like for like (thesis Fig. 6.10); 3000 episodes. See fleet-n3-safe-maddpg.yaml for how the
# settings were reached, and docs/results-fleet.md.
algorithm: maddpg
world: fleet
env:
  num_agents: 3
  control_hz: 5.0
  episode_length: 70
  reach_radius_m: 0.5
  safety_margin_m: 0.4
  reward: shaped
  progress_weight: 5.0
  heading_weight: 0.2
  distance_weight: 0.3
  reach_bonus: 5.0
  collision_penalty: 10.0
  max_pitch_rad: 0.2
seed: 1
learner:
  actor_lr: 0.001
  critic_lr: 0.001
  tau: 0.01
  gamma: 0.95
  hidden: [64, 64]
  activation: relu
  batch_size: 512
  buffer_size: 300000
  steps_per_update: 4
  warmup_transitions: 2048
exploration:
  episodes: 3000
  exploration_episodes: 700
  init_noise_scale: 0.3
  final_noise_scale: 0.0
log_interval_episodes: 50
checkpoint_interval_episodes: 200
