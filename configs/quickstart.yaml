# The quickstart: the built-in benchmark on 2 CPU cores in under 30 minutes (`make quickstart`).
# Generates data/quickstart on first use (4 room types × 10 small scenes: 7 train, 2 val, 1 test each),
# trains a small Graph-MambaNav (stream memory) by DAgger on the shortest-path expert (docs/training.md),
# validates on the val scenes, and `gmn quickstart` then tests the best checkpoint on the held-out
# test scenes beside the random, rule and oracle agents. What differs from the paper's config: see the README.
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 200         # updates between validations (200 × 16 envs × 16 steps ≈ 51.2 k env steps)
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
    view_change: true               # not in the paper: how much the view changed since the last step (a blocked
                                    # MoveAhead shows 0); docs/training.md, "The greedy collapse"
  algo:
    algorithm: dagger               # imitation of the shortest-path expert on the states the mixed policy visits
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 300000         # ≈ 11 min on 2 cores; 200 k → 300 k gave +6 val SR before PPO, +1–8 after (docs/training.md)
    lr: 0.001
    gamma: 0.99
    gae_lambda: 1.0
    value_coef: 0.1                 # the critic only rides along (an RL fine-tune would start from it)
    max_grad_norm: 10.0
    imitation_coef: 1.0
    imitation_target: optimal_set   # −log Σ π over every shortest-path action (turn ties are not in the frame)
    expert_mix_start: 1.0
    expert_mix_end: 0.0
    expert_mix_steps: 60000         # β: the expert drives at first, the policy alone after 60 k env steps
    dagger_replay: 1                # one more gradient step per rollout on a past rollout
    dagger_buffer: 16
  env:
    data_dir: data/quickstart
    synth_scenes_per_type: 10
    synth_room_size: [2.0, 3.0]
    synth_images: false
    max_steps: 30
  evaluation:
    val_episodes: 192               # all 48 per room type: a 48-episode val is ±7 SR, too noisy to pick a checkpoint
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    num_envs: 8
