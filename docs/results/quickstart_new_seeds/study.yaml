# Two fresh training seeds (5, 6) of the shipped quickstart recipe, trained after its test-time sampling
# temperature (0.4) was chosen on val with seeds 0-4: does the +15 SR margin over the rule hold on runs the
# choice never saw? Run from the repository root (≈ 35-45 min on 2 cores, resumable):
#   gmn study --config docs/results/quickstart_new_seeds/study.yaml
# Each finished run is copied into this folder (publish). Its recipe follows the shipped configs, as
# configs/studies/quickstart_seeds.yaml does.
name: quickstart_new_seeds
out: runs/studies/quickstart_new_seeds
publish: docs/results/quickstart_new_seeds
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [5, 6]
rows:
  full: []
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
