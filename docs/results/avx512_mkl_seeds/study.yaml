# The shipped quickstart recipe at two training seeds (1, 2) on the AVX-512 host of 2026-12-25 with
# gmn.mkl_dispatch on (torch's MKL on its AVX-512 path: other kernels, so other weights than
# docs/results/avx512_seeds/, which trained on MKL's generic path). Do the seeds still land where
# the runs before did? The same study settings as docs/results/avx512_seeds/. Run from the repository
# root (≈ 25-35 min on 2 cores, resumable):
#   gmn study --config docs/results/avx512_mkl_seeds/study.yaml
name: quickstart_avx512_mkl_seeds
out: runs/studies/quickstart_avx512_mkl_seeds
publish: docs/results/avx512_mkl_seeds
recipe:
  - configs/quickstart.yaml
  - configs/quickstart_finetune.yaml
seeds: [1, 2]
rows:
  full: []
test_args: [--model.evaluation.test_episodes_per_room_type=50]   # 200 test episodes × 3 runs (+ greedy)
workers: 2
threads_per_worker: 1
