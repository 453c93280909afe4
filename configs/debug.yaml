# Tiny end-to-end run (seconds of training): one small generated kitchen, a tiny model, 2 envs.
# gmn fit --config configs/debug.yaml   (generates data/debug on first use, ~30 s)
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 4
  default_root_dir: runs/debug
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/debug, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val/SR, mode: max, save_last: true, filename: "best-{step}"}
model:
  config:
    vocabulary: ai2thor
    d_model: 16
    spatial_layers: 1
    temporal_layers: 1
    memory_length: 4
    memory_mode: stream
    attention_heads: 2
    d_state: 4
    expand: 1
    visual_channels: 8
    action_embedding: 4
    fusion_channels: 4
    lstm_hidden: 32
    lstm_layers: 1
  algo:
    algorithm: a2c
    num_envs: 2
    rollout_steps: 8
    total_env_steps: 128
    lr: 0.001
  env:
    data_dir: data/debug
    room_types: [kitchen]
    synth_scenes_per_type: 1
    synth_room_size: [2.5, 3.0]
    synth_images: false
    max_steps: 16
    eval_max_steps: 20
  evaluation:
    val_episodes: 4
    test_episodes_per_room_type: 6
    runs: 2
    num_envs: 2
