# The shipped quickstart recipe at two training seeds (1, 2) on an AVX-512 host (2-core AMD EPYC with
# avx512f / avx512_vnni / avx512_bf16, 2026-12-25), the code of cb6c08f: its float kernels round
# differently from the AVX2 hosts' that trained every run before (README, "The digits are those of one
# CPU"), so do the seeds land where those runs did? The same study settings as
# docs/results/fused_training/. Run from the repository root (≈ 35-45 min on 2 cores, resumable):
#   gmn study --config docs/results/avx512_seeds/study.yaml
name: quickstart_avx512_seeds
out: runs/studies/quickstart_avx512_seeds
publish: docs/results/avx512_seeds
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [1, 2]
rows:
  full: []
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
