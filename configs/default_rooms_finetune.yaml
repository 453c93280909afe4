# The default-rooms run's second stage, as the quickstart's: PPO on the success reward with the
# expert's labels as an auxiliary loss, 51.2 k env steps, from the DAgger run of configs/default_rooms.yaml.
#   gmn fit --config configs/default_rooms_finetune.yaml --model.algo.init_weights <its best-*.ckpt>
#   gmn test --config configs/default_rooms_finetune.yaml --ckpt_path <this run's best-*.ckpt>
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 100         # updates between validations (100 × 16 envs × 16 steps ≈ 25.6 k env steps)
  default_root_dir: runs/default_rooms_finetune
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/default_rooms_finetune, name: csv}
    - class_path: lightning.pytorch.loggers.WandbLogger
      init_args: {project: gmn, name: default_rooms_finetune, save_dir: runs/default_rooms_finetune, offline: true}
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
    algorithm: ppo
    init_weights: runs/default_rooms/csv/version_0/checkpoints/last.ckpt  # or the DAgger run's best-*.ckpt (docs/results/default_rooms)
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 51200          # 2 validations, as the quickstart's fine-tune
    lr: 0.0002
    gamma: 0.99
    gae_lambda: 0.95
    value_coef: 0.5
    entropy_coef: 0.005
    ppo_epochs: 2
    max_grad_norm: 10.0
    imitation_coef: 0.5
    imitation_target: optimal_set
  env:
    data_dir: data/default_rooms
    synth_scenes_per_type: 10
    synth_images: false
    obs_source: hdf5                # as configs/default_rooms.yaml
    max_steps: 60
  evaluation:
    val_episodes: 48
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    num_envs: 8
