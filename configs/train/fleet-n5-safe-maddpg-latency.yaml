# Safe-MADDPG in the 3D fleet world, N = 5, trained for flight through a ground station's links:
# fleet-n5-safe-maddpg's settings (one shared actor, 6000 episodes), except that every episode
# applies each action 0 or 1 policy steps (0 or 0.2 s) late, drawn per episode, and each vehicle
# observes the action it was last given, as in fleet-n3-safe-maddpg-latency, and the safety layer
# keeps a braking distance for 1 m/s^2 of closing deceleration (fleet-n5-safe-maddpg has none). See
# docs/results-fleet.md.
algorithm: safe-maddpg
world: fleet
env:
  num_agents: 5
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
  shared_actor: true
exploration:
  episodes: 6000
  exploration_episodes: 700
  init_noise_scale: 0.3
  final_noise_scale: 0.0
safety:
  random_walk_episodes: 200
  updates: 2000
  batch_size: 512
  horizon_steps: 3
  inputs: pair_state
  learn_drift: true
  partner_actions: true
  margin: 0.3
  braking_decel: 1.0
log_interval_episodes: 50
checkpoint_interval_episodes: 200
