# The paper's ablations (Tables II, IV, V) on the built-in benchmark's quickstart scenes, 3 seeds each.
#   gmn study --config configs/studies/ablations.yaml    # run or resume; `--dry_run true` shows the plan
#   gmn study --config configs/studies/ablations.yaml --until +2h   # one sitting; the next resumes
# Each finished run is published to docs/results/ablations/runs/ (commit it): a new checkout resumes
# from there, so a sitting's finished runs survive the machine.
# One shared recipe for every row: the quickstart's as of b5d0c2d (DAgger 300 k env steps, then PPO
# 102.4 k, checkpoint by val/SR; chosen on val scenes, docs/training.md), frozen in
# configs/studies/ablations_recipe/ so the published runs stay this study's when the quickstart moves
# on (docs/studies.md, *The recipe is frozen*). A row changes only the paper's switches (configs/ablations/*.yaml).
# Budget: 8–62 min per run on one core (full ≈ 28, C-P ≈ 62); 30 runs on 2 workers ≈ 7.4–8.3 h over sittings (docs/studies.md).
name: ablations
out: runs/studies/ablations
publish: docs/results/ablations
recipe:
  - configs/studies/ablations_recipe/quickstart.yaml
  - configs/studies/ablations_recipe/quickstart_finetune.yaml
seeds: [0, 1, 2]
rows:
  full: []                                                  # Table IV rows 4 / 10, Table II
  transformer: [configs/ablations/table1_transformer.yaml]  # Table I / II: Transformer in place of Mamba
  baseline: [configs/ablations/table4_1_baseline.yaml]      # Table IV row 1 (no graph)
  ls: [configs/ablations/table4_2_ls.yaml]                  # row 2
  ls_gs: [configs/ablations/table4_3_ls_gs.yaml]            # row 3 (w/o TS)
  ro_gs: [configs/ablations/table4_8_random_order.yaml]     # row 8 (GS over a random order)
  cp_ts: [configs/ablations/table4_9_current_to_past.yaml]  # row 9 (C-P temporal order; window memory)
  noise30: [configs/ablations/table5_noise30.yaml]          # Table V, 30 % noisy prior
  full_T4: [configs/ablations/fig4_T4.yaml]                 # Fig. 4: T = 4 / 8 (full) / 16
  full_T16: [configs/ablations/fig4_T16.yaml]
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
report: {memory_length: 8}                                  # the tables use T = 8; the T sweep feeds Fig. 4
workers: 2
threads_per_worker: 1
