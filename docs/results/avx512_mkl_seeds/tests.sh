#!/bin/bash
# usage: tests.sh SEED — this study's PPO-stage best checkpoint of SEED on the other generator's 100 test
# episodes at temperature 0.4 (docs/results/throughput_windows/tests.sh with this study's folders).
exec bash docs/results/throughput_windows/tests.sh "$1" runs/studies/quickstart_avx512_mkl_seeds \
  docs/results/avx512_mkl_seeds runs/avx512_mkl_seeds
