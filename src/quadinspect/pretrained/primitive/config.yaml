out: runs/primitive/routed5
teacher_iterations: 700
student_iterations: 400
save_every: 50
keep: 2
teacher_init: ''
student_init: checkpoints/primitive/stage_e/primitive.pt  # the shipped stage E, which this stage (F) fine-tuned
seed: 0
task:
  num_envs: 256
  library: ''
  clips:
  - a1_backward
  - a1_crawl
  - a1_fast_crawl
  - a1_fast_run
  - a1_flying_trot
  - a1_high_leap
  - a1_high_step
  - a1_jump
  - a1_leap
  - a1_run
  - a1_side_left
  - a1_side_right
  - a1_spin
  - a1_spin_cw
  - a1_turn_left
  - a1_turn_right
  - a1_walk
  - laikago_backward
  - laikago_crawl
  - laikago_fast_crawl
  - laikago_fast_run
  - laikago_high_step
  - laikago_jump
  - laikago_leap
  - laikago_run
  - laikago_side_left
  - laikago_side_right
  - laikago_spin
  - laikago_spin_cw
  - laikago_turn_left
  - laikago_turn_right
  - laikago_walk
  - spirit40_backward
  - spirit40_fast_run
  - spirit40_flying_trot
  - spirit40_high_leap
  - spirit40_high_step
  - spirit40_jump
  - spirit40_leap
  - spirit40_run
  - spirit40_side_left
  - spirit40_side_right
  - spirit40_spin
  - spirit40_spin_cw
  - spirit40_turn_left
  - spirit40_turn_right
  - spirit40_walk
  clip_files: []
  ref_offsets_s:
  - 0.01
  - 0.03
  history: 3
  action_scale: 0.25
  action_base: current
  rewards:
    root_pose: 0.15
    root_vel: 0.1
    end_effector: 0.1
    joint_pos: 0.6
    joint_vel: 0.05
  max_tilt_rad: 1.0471975511965976
  max_root_error_m: 0.5
  max_orientation_error_rad: 1.0
  max_episode_s: 20.0
  sampler_floor: 0.1
  sampler_ema: 0.02
  start_uniform: true
  incline_share: 0.5
  incline_deg_range:
  - 2.0
  - 15.0
  incline_planes: 16
  seed: 0
  sim:
    num_envs: 64
    substeps: 5
    num_workers: -1
    foot_friction_range:
    - 0.4
    - 1.0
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
ppo:
  num_steps_per_env: 24
  learning_rate: 0.0003
  schedule: fixed
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  entropy_coef: 0.0
  value_loss_coef: 1.0
  max_grad_norm: 1.0
  desired_kl: 0.01
  actor_hidden:
  - 256
  - 256
  - 256
  critic_hidden:
  - 256
  - 256
  - 256
  init_std: 0.5
dagger:
  num_steps_per_env: 24
  buffer_size: 400000
  batch_size: 2048
  updates_per_iteration: 16
  learning_rate: 0.001
  beta_iterations: 150
  freeze_codebook: true
  freeze_encoder: false
  anchor: runs/primitive/routed4/anchors/anchor.npz
  anchor_weight: 48.0
  encoder_anchor: runs/primitive/routed4/anchors/encoder_anchor.npz
  encoder_anchor_weight: 4.0
  second_teacher: checkpoints/primitive/leap_teacher_v2/teacher.pt
  second_teacher_clips:
  - a1_leap
  - laikago_leap
  - spirit40_leap
  - a1_high_leap
  - spirit40_high_leap
  - laikago_fast_crawl
  third_teacher: checkpoints/primitive/fastrun_teacher_v1/teacher.pt
  third_teacher_clips:
  - a1_fast_run
  - spirit40_fast_run
  - laikago_fast_run
vqvae:
  encoder_hidden:
  - 256
  - 256
  code_dim: 32
  num_codes: 256
  decoder_hidden:
  - 128
  - 256
  - 256
  decoder_sees_proprio: true
  activation: elu
  ema_decay: 0.99
  commitment: 0.25
  dead_code_count: 0.03
