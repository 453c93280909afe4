# The quickstart's second stage (`make quickstart` = `gmn quickstart`, which passes the DAgger run's
# best checkpoint as algo.init_weights): PPO on the success reward and a cost for blocked moves (below),
# 102.4 k env steps (≈ 5 min on 2 cores), same data and model. By hand:
#   gmn fit --config configs/quickstart_finetune.yaml --model.algo.init_weights <a DAgger best-*.ckpt>
# Measured (docs/training.md, "RL fine-tune"): without the expert's labels as an auxiliary loss the
# premature Done falls by half; val SR 76.0 -> 86.3 from the same DAgger checkpoint.
seed_everything: 0
trainer:
  max_epochs: -1                  # training stops on model.algo.total_env_steps
  val_check_interval: 100         # updates between validations (100 × 16 envs × 16 steps ≈ 25.6 k env steps)
  default_root_dir: runs/quickstart_finetune
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/quickstart_finetune, name: csv}
    - class_path: lightning.pytorch.loggers.WandbLogger
      init_args: {project: gmn, name: quickstart_finetune, save_dir: runs/quickstart_finetune, offline: true}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      # The best checkpoint for sampled and greedy play alike: the mean of the two val SRs
      # (evaluation.val_greedy; docs/training.md, "Choosing the checkpoint").
      init_args: {monitor: val/SR_mean, mode: max, save_last: true, filename: "best-{step}"}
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
    algorithm: ppo
    init_weights: runs/quickstart/csv/version_0/checkpoints/last.ckpt  # gmn quickstart passes the DAgger run's best checkpoint
    num_envs: 16
    rollout_steps: 16
    total_env_steps: 102400         # 4 validations of 192 val episodes (docs/training.md, "The PPO stage's budget")
    lr: 0.0002
    gamma: 0.99
    gae_lambda: 0.95
    value_coef: 0.5
    entropy_coef: 0.005
    ppo_epochs: 2
    max_grad_norm: 10.0
    ema_decay: 0.98                  # validate, keep and test an average of the weights (θ̄ ← 0.98 θ̄ + 0.02 θ per
                                     # update); five paired seeds on val: greedy +2.4, sampled +0.8 (docs/training.md,
                                     # "Averaged weights in the PPO stage")
    imitation_coef: 0.0              # no expert labels: at 0.5 their Done at the 1.5 m boundary, which the box
                                     # alone does not show, fought the reward (val 76.0 vs 86.3, docs/training.md)
  env:
    data_dir: data/quickstart
    synth_scenes_per_type: 10
    synth_room_size: [2.0, 3.0]
    synth_images: false
    max_steps: 30
    collision_penalty: 0.03         # not in the paper: −0.03 for a move that changes nothing (a MoveAhead into a
                                    # wall); three seeds on val: greedy +3.3, sampled +1.4 (docs/training.md,
                                    # "A penalty for a move that changes nothing")
  evaluation:
    val_episodes: 192               # all 48 per room type: a 48-episode val is ±7 SR, too noisy to pick a checkpoint
    val_greedy: true                # each validation also plays the list greedily (≈ 5 s more)
    test_episodes_per_room_type: 25
    runs: 3
    greedy: false
    sample_done_offset: 0.0         # −2 on the Done logit of the sampled row: +2.0 SR but −8.6 SPL on test at five seeds
                                    # (docs/evaluation.md, "Calibrating the stop"), so the quickstart does not use it
    sample_temperature: 0.4         # the sampled row draws from softmax(logits / 0.4): chosen on val (+2.4 SR, +4.6 SPL);
                                    # on test +1.8 SR, +4.1 SPL at five seeds (docs/evaluation.md, "Sampling temperature")
    num_envs: 8
