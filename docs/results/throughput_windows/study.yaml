# The shipped quickstart recipe at two training seeds (1, 2) on the code of 60f1e68, whose update reads
# the stream memory as windows of one sequence (float rounding differs from the code before, so the
# training runs are not bitwise the old ones): do the seeds land where the five seeds of the code before
# did (docs/results/quickstart_temperature/, seeds 0-4, the same study settings)? Run from the
# repository root (≈ 35-45 min on 2 cores, resumable):
#   gmn study --config docs/results/throughput_windows/study.yaml
name: quickstart_windows_seeds
out: runs/studies/quickstart_windows_seeds
publish: docs/results/throughput_windows
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [1, 2]
rows:
  full: []
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
