# The shipped quickstart recipe (configs/quickstart.yaml, then configs/quickstart_finetune.yaml from its best
# checkpoint, as `make quickstart` runs it) at five training seeds, each tested on the 200 test episodes:
#   gmn study --config configs/studies/quickstart_seeds.yaml                 # run or resume
#   gmn study --config configs/studies/quickstart_seeds.yaml --dry_run true  # the plan only
# Unlike the ablation study the recipe is not frozen: it follows the shipped configs, and a changed config
# changes the runs' digest, so an old run is never mixed in (docs/studies.md, "Nothing mixed").
# Budget on 2 cores: ≈ 35 min per two seeds side by side (DAgger 24 min, PPO 9, test 2), ≈ 1.6 h for five.
# Figures of this recipe at five seeds: docs/results/quickstart_ema/ (since the PPO stage's averaged weights,
# b13dfcc; the study's own run of the recipe before them: docs/results/quickstart_study/).
name: quickstart_seeds
out: runs/studies/quickstart_seeds
publish: docs/results/quickstart_study_ema   # the recipe with averaged weights (docs/results/quickstart_study: the one before)
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [0, 1, 2, 3, 4]
rows:
  full: []
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
