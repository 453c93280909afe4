seed_everything: 2
trainer:
  max_epochs: -1
  val_check_interval: 100
  default_root_dir: runs/studies/quickstart_avx512_mkl_seeds/full/seed2/stage1
  logger:
  - class_path: lightning.pytorch.loggers.CSVLogger
    init_args:
      save_dir: runs/studies/quickstart_avx512_mkl_seeds/full/seed2/stage1
      name: csv
  - class_path: lightning.pytorch.loggers.WandbLogger
    init_args:
      project: gmn
      name: quickstart_avx512_mkl_seeds-full-seed2-stage1
      save_dir: runs/studies/quickstart_avx512_mkl_seeds/full/seed2/stage1
      offline: true
  callbacks:
  - class_path: lightning.pytorch.callbacks.ModelCheckpoint
    init_args:
      monitor: val/SR_mean
      mode: max
      save_last: true
      filename: best-{step}
model:
  config:
    vocabulary: ai2thor
    d_model: 64
    spatial_layers: 1
    temporal_layers: 1
    memory_length: 8
    memory_mode: stream
    visual_channels: 32
    fusion_channels: 16
    lstm_hidden: 128
    lstm_layers: 1
    view_change: true
  algo:
    algorithm: ppo
    init_weights: runs/studies/quickstart_avx512_mkl_seeds/full/seed2/stage0/csv/version_0/checkpoints/best-step=2344.ckpt
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 102400
    lr: 0.0002
    gamma: 0.99
    gae_lambda: 0.95
    value_coef: 0.5
    entropy_coef: 0.005
    ppo_epochs: 2
    max_grad_norm: 10.0
    ema_decay: 0.98
    imitation_coef: 0.0
  env:
    data_dir: data/quickstart
    synth_scenes_per_type: 10
    synth_room_size:
    - 2.0
    - 3.0
    synth_images: false
    max_steps: 30
    collision_penalty: 0.03
  evaluation:
    val_episodes: 192
    val_greedy: true
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    sample_done_offset: 0.0
    sample_temperature: 0.4
    num_envs: 8
