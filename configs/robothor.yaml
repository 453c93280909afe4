# Paper settings on RoboTHOR (the task: docs/task.md): the 12 RoboTHOR categories, d = 256, T = 35, A3C recipe.
# Data: RoboTHOR offline data in the same per-scene format (docs/data_format.md) with a splits.json
# (60 train / 5 val / 10 test apartments, paper Sec. V-A) at env.data_dir.
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 2000        # updates between validations (2000 × 12 envs × 50 steps = 1.2 M env steps)
  default_root_dir: runs/robothor
  logger:
    - class_path: lightning.pytorch.loggers.WandbLogger
      init_args: {project: gmn, name: robothor, save_dir: runs/robothor, offline: true}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/robothor, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val/SR, mode: max, save_last: true, filename: "best-{step}"}
model:
  config:
    vocabulary: robothor
    text_embeddings: minilm
    prior: llm
    d_model: 256
    spatial_layers: 2
    temporal_layers: 2
    memory_length: 35
    memory_mode: window
    sequence_model: mamba
  algo:
    algorithm: a2c
    num_envs: 12
    rollout_steps: 50
    total_env_steps: 200000000
    lr: 0.0001
    gamma: 0.99
    gae_lambda: 1.0
    entropy_coef: 0.01
    value_coef: 0.5
    max_grad_norm: 100.0
  env:
    data_dir: data/RoboTHOR_offline_data
    max_steps: 30
    vectorization: async
  evaluation:
    val_episodes: 200
    test_episodes_per_room_type: 250
    runs: 3
    greedy: false
