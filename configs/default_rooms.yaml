# The built-in benchmark at its own room sizes (2.5–5.5 m sides, AI2-THOR-like; docs/benchmark.md):
# the quickstart's recipe (DAgger on the shortest-path expert, small stream model) with a budget of
# about 2 h of training on 2 CPU cores. Resumable: rerun the same command with
# `--ckpt_path runs/default_rooms/csv/version_0/checkpoints/last.ckpt` to go on after a stop.
#   gmn fit --config configs/default_rooms.yaml
#   gmn test --config configs/default_rooms.yaml --ckpt_path <best.ckpt>
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 400         # updates between validations (400 × 16 × 16 ≈ 102 k env steps)
  default_root_dir: runs/default_rooms
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/default_rooms, name: csv}
    - class_path: lightning.pytorch.loggers.WandbLogger
      init_args: {project: gmn, name: default_rooms, save_dir: runs/default_rooms, offline: true}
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
    algorithm: dagger
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 1200000        # ≈ 1.5–2 h on 2 cores at the quickstart's DAgger rate (170–240 env steps/s)
    lr: 0.001
    value_coef: 0.1
    max_grad_norm: 10.0
    imitation_coef: 1.0
    imitation_target: optimal_set
    expert_mix_steps: 200000
    dagger_replay: 1
    dagger_buffer: 16
  env:
    data_dir: data/default_rooms
    synth_scenes_per_type: 10       # 7 train, 2 val, 1 test per room type; sizes: the generator's per-type default
    synth_images: false
    obs_source: hdf5                # ~5 k states per room: 40 tables would not fit the in-memory cache
    max_steps: 60                   # larger rooms: longer shortest paths than the field's 30-step training limit allows
  evaluation:
    val_episodes: 48
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    num_envs: 8
