out: runs/skill/cubes_v26_gap3_seed1
primitive: ''
save_every: 25
keep: 30
seed: 1
task:
  scenario: cubes
  num_envs: 256
  speed_range:
  - 0.5
  - 3.0
  focus_speed_fraction: 0.0
  focus_speed_range:
  - 0.5
  - 1.0
  flat_target_range:
  - 15.0
  - 20.0
  flat_bearing_range: 3.141592653589793
  success_radius_m: 0.5
  time_factor: 2.0
  time_extra_s: 5.0
  reward_variant: progress
  rewards:
    direction: 0.2
    distance: 0.2
    speed: 1.0
  progress_window_s: 0.2
  arrival_bonus_steps: 100.0
  max_tilt_rad: 1.0471975511965976
  world_refresh_prob: 0.1
  history: 3
  scenario_seed_offset: 0
  seed: 0
  sim:
    num_envs: 64
    substeps: 5
    num_workers: -1
    foot_friction_range:
    - 0.2
    - 0.7
    max_joint_vel_radps: 60.0
    max_root_vel_mps: 20.0
    seed: 0
    physics:
      timestep_s: 0.002
      cone: pyramidal
      integrator: implicitfast
      iterations: 20
      ls_iterations: 10
      contact_timeconst_s: 0.005
    pd:
      kp_nm_per_rad: 50.0
      kd_nm_s_per_rad: 0.5
      hip_thigh_torque_limit_nm: 23.7
      calf_torque_limit_nm: null
  sensors:
    height_map:
      length_m: 1.6
      width_m: 1.0
      resolution_m: 0.1
      forward_offset_m: 0.0
    depth:
      width: 16
      height: 12
      fov_h_deg: 87.0
      fov_v_deg: 58.0
      max_range_m: 3.0
      position_m:
      - 0.3
      - 0.0
      - 0.05
      pitch_deg: 20.0
      rate_hz: 20.0
    rays:
      num_rays: 72
      max_range_m: 5.0
      height_offset_m: 0.0
    march_step_m: 0.1
  curriculum:
    enabled: false
    init_min_level: 0.0
    init_max_level: 0.0
    step: 0.1
    demote_below: 0.5
prior:
  iterations: 100
  num_steps_per_env: 24
  learning_rate: 0.0001
  epochs: 4
  num_mini_batches: 4
  replay_rollouts: 16
  beta_iterations: 0
  beta_min: 0.5
  driver_switch: rollout
  stint_s: 3.0
  teacher_resync: false
  stall_handover_s: 0.0
  stall_progress_m: 0.2
  stall_recover_s: 2.0
  stagger_s: 20.0
  label_temperature: 0.1
  label_scale: mean
  spin_label_weight: 1.0
  ema_decay: 0.0
  target_features: false
  target_features_lr: 0.001
  teacher:
    spin_bearing_rad: 0.9
    turn_bearing_rad: 0.25
    min_dwell_s: 0.3
    velocity_weight: 0.003
    steer_gain: 2.0
    steer_max_rate: 0.6
    accel_mps2: 0.5
    mirror_spin: false
    anchored: true
    max_lead_m: 0.35
    max_heading_error_rad: 0.6
    rematch_every_step: false
    resync_every_step: false
    anchor_lead_s: 0.0
    min_primitive_success: 0.9
    fast_runs: false
    exclude_clips:
    - laikago_run
    - a1_run
    - a1_flying_trot
    - spirit40_flying_trot
    crawl_lookahead_m: 0.5
    crawl_slow_m: 0.5
    step_lookahead_m: 0.6
    step_max_top_m: 0.25
    leap_lookahead_m: 0.0
    leap_timing: false
    leap_timing_horizon_s: 2.0
    leap_timing_margin_m: 0.03
    leap_commit_m: 0.3
    detour_lookahead_m: 1.0
    detour_from: rays
    gap_half_width_m: 0.3
    gap_length_m: 3.0
    gap_max_speed_mps: 0.0
    detour_clearance_m: 0.4
    crawl_clearance_m: 0.4
    crawl_margin_m: 0.45
    follow_slope: true
    slope_pitch_gain: 1.0
    slope_gait: none
    slope_gait_deg: 5.0
    slope_cap_mps: 1.5
    stall_walk_s: 0.0
    stall_walk_progress_m: 0.3
    use_turn_clips: false
    approach_walk_m: 0.0
  init_checkpoint: checkpoints/skill/cubes_v15_e/prior/checkpoints/model_125.pt
ppo:
  iterations: 2000
  num_steps_per_env: 24
  learning_rate: 0.0003
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.003
  gamma: 0.99
  lam: 0.95
  prior_coef: 0.5
  critic_warmup_iterations: 30
  init_temperature: 0.3
  prior_decay_iterations: 500
  kl_coef: 0.0
  kl_decay_iterations: 0
  kl_coef_min: 0.0
  init_checkpoint: ''
stage: prior
