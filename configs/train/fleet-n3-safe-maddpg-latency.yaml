# Safe-MADDPG in the 3D fleet world, N = 3, trained for flight through a ground station's links.
# fleet-n3-safe-maddpg's settings, except that every episode applies each action 0 or 1 policy
# steps (0 or 0.2 s) late, drawn per episode, and each vehicle observes the action it was last given
# (the one still in flight under latency). fleet-n3-safe-maddpg loses most of its success to a
# one-step delay (0.93 -> 0.24 in-process), which is what 100 ms of one-way link delay amounts to at
# 5 Hz (docs/results-fleet.md). The safety layer's braking term assumes 1 m/s^2 of closing
# deceleration (2 in fleet-n3-safe-maddpg): under the delay a pair brakes later than it plans, and
# with 2 m/s^2 the layer became infeasible at closing speeds of 3 m/s, metres too late.
algorithm: safe-maddpg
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
  action_delay_jitter_steps: 1
  observe_previous_action: true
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
  episodes: 4000
  exploration_episodes: 700
  init_noise_scale: 0.3
  final_noise_scale: 0.0
safety:
  random_walk_episodes: 200
  updates: 2000
  batch_size: 512
  horizon_steps: 2
  inputs: pair_state
  learn_drift: true
  partner_actions: true
  margin: 0.2
  braking_decel: 1.0
log_interval_episodes: 50
checkpoint_interval_episodes: 200
