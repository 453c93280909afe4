# The quickstart: the built-in benchmark on 2 CPU cores in under 30 minutes (`make quickstart`).
# Generates data/quickstart on first use (4 room types × 4 small scenes: 2 train, 1 val, 1 test each),
# trains a small Graph-MambaNav (stream memory) with A2C + L-sTDE shaping + a warm-up curriculum,
# validates on the val scenes, and `gmn quickstart` then tests the best checkpoint on the held-out
# test scenes against a random agent. What differs from the paper's config: see the README.
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 100         # updates between validations (100 × 16 envs × 16 steps ≈ 25.6 k env steps)
  default_root_dir: runs/quickstart
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/quickstart, name: csv}
    - class_path: lightning.pytorch.loggers.WandbLogger
      init_args: {project: gmn, name: quickstart, save_dir: runs/quickstart, offline: true}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val/SR, mode: max, save_last: true, filename: "best-{step}"}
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
  algo:
    algorithm: a2c
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 64000          # the 120 k-step run peaked on val at 25.6 k; 64 k keeps the quickstart well under 30 min
    lr: 0.0007
    gamma: 0.99
    gae_lambda: 1.0
    entropy_coef: 0.01
    value_coef: 0.5
    max_grad_norm: 100.0
  env:
    data_dir: data/quickstart
    synth_scenes_per_type: 4
    synth_room_size: [2.0, 3.0]
    synth_images: false
    max_steps: 30
    shaping_coef: 0.1
    curriculum_start: 4
    curriculum_growth_steps: 6000
    curriculum_max: 14
  evaluation:
    val_episodes: 48
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    num_envs: 8
