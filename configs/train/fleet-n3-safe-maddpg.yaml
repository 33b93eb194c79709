# Safe-MADDPG in the 3D JSBSim fleet world, N = 3 (issue 6). Started from the Webots column of
# thesis Table 5.4 (2000 exploration episodes, initial noise 0.3 -> 0.0) and tuned: 5 Hz policy
# rate, 70-step (14 s) episodes after the ascent, a 0.5 m reach radius (5 % of the arena, as in
# 2D), the shaped reward with a hover bonus of 5 per step inside it, pitch limited to 0.2 rad,
# Adam at 1e-3 and batch 512 (the particle preset's, not Table 5.3's 0.01 / 1024), one update per
# 4 environment steps, 4000 episodes of which the noise anneals over the first 700 (success rose
# only in the noise-free episodes). The safety layer reads each pair's state (pair_state), models
# both partners' actions, and constrains the separation less the pair's braking distance at
# 2 m/s^2 (braking_decel) 2 steps (0.4 s) ahead with a 0.2 margin: with the scripted controller
# (174 collisions per 1000 episodes alone) two fits of this layer let 0 and 8 through over 500
# episodes at 0.98 and 0.966 success, two fits of the plain separation 3 steps ahead 10 and 34 at
# 0.912 and 0.942 (docs/results-fleet.md). No demonstrations: warm
# starts from the scripted controller (exploration.demonstration_episodes / imitation_updates) did
# worse here. See docs/results-fleet.md.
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
  braking_decel: 2.0
log_interval_episodes: 50
checkpoint_interval_episodes: 200
