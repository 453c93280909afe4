# The shipped quickstart recipe at two training seeds (1, 2) on the code of 2026-12-25, whose update runs
# Mamba's conv + SiLU and softplus + scan + D skip + gate as fused C passes with their own backward (float
# rounding differs from the code before, so the training runs are not bitwise the old ones): do the seeds
# land where the ten runs before did (docs/results/throughput_windows/, docs/results/quickstart_temperature/,
# the same study settings)? Run from the repository root (≈ 35-45 min on 2 cores, resumable):
#   gmn study --config docs/results/fused_training/study.yaml
name: quickstart_fused_training_seeds
out: runs/studies/quickstart_fused_training_seeds
publish: docs/results/fused_training
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [1, 2]
rows:
  full: []
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
