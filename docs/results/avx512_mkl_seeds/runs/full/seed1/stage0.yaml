seed_everything: 1
trainer:
  max_epochs: -1
  val_check_interval: 200
  default_root_dir: runs/studies/quickstart_avx512_mkl_seeds/full/seed1/stage0
  logger:
  - class_path: lightning.pytorch.loggers.CSVLogger
    init_args:
      save_dir: runs/studies/quickstart_avx512_mkl_seeds/full/seed1/stage0
      name: csv
  - class_path: lightning.pytorch.loggers.WandbLogger
    init_args:
      project: gmn
      name: quickstart_avx512_mkl_seeds-full-seed1-stage0
      save_dir: runs/studies/quickstart_avx512_mkl_seeds/full/seed1/stage0
      offline: true
  callbacks:
  - class_path: lightning.pytorch.callbacks.ModelCheckpoint
    init_args:
      monitor: val/SR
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
    algorithm: dagger
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 300000
    lr: 0.001
    gamma: 0.99
    gae_lambda: 1.0
    value_coef: 0.1
    max_grad_norm: 10.0
    imitation_coef: 1.0
    imitation_target: optimal_set
    expert_mix_start: 1.0
    expert_mix_end: 0.0
    expert_mix_steps: 60000
    dagger_replay: 1
    dagger_buffer: 16
  env:
    data_dir: data/quickstart
    synth_scenes_per_type: 10
    synth_room_size:
    - 2.0
    - 3.0
    synth_images: false
    max_steps: 30
  evaluation:
    val_episodes: 192
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    num_envs: 8
