# The paper's ablations (Tables II, IV, V) on the built-in benchmark's quickstart scenes, 3 seeds each.
#   gmn study --config configs/studies/ablations.yaml    # run or resume; `--dry_run true` shows the plan
#   gmn report --runs runs/studies/ablations --out docs/results/ablations
# One shared recipe for every row: the quickstart's (DAgger 300 k env steps, then PPO 102.4 k; chosen
# on val scenes, docs/training.md). A row changes only the paper's switches (configs/ablations/*.yaml).
# Budget: ≈ 20 min per run on one core; 24 runs on 2 workers ≈ 5 h (docs/studies.md).
name: ablations
out: runs/studies/ablations
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [0, 1, 2]
rows:
  full: []                                                  # Table IV rows 4 / 10, Table II
  baseline: [configs/ablations/table4_1_baseline.yaml]      # Table IV row 1 (no graph)
  ls: [configs/ablations/table4_2_ls.yaml]                  # row 2
  ls_gs: [configs/ablations/table4_3_ls_gs.yaml]            # row 3 (w/o TS)
  ro_gs: [configs/ablations/table4_8_random_order.yaml]     # row 8 (GS over a random order)
  cp_ts: [configs/ablations/table4_9_current_to_past.yaml]  # row 9 (C-P temporal order; window memory)
  noise30: [configs/ablations/table5_noise30.yaml]          # Table V, 30 % noisy prior
  transformer: [configs/ablations/table1_transformer.yaml]  # Table I / II: Transformer in place of Mamba
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
