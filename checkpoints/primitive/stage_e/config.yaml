out: runs/primitive/incline_v5
teacher_iterations: 700
student_iterations: 300
save_every: 50
keep: 2
teacher_init: checkpoints/primitive/v4/teacher/teacher.pt
student_init: runs/prim_d2/hybrid.pt
seed: 0
task:
  num_envs: 256
  library: ''
  clips: []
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
  anchor: runs/prim_d2/anchor.npz
  anchor_weight: 4.0
  encoder_anchor: runs/prim_d2/enc_anchor.npz
  encoder_anchor_weight: 4.0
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
