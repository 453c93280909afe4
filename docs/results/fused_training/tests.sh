#!/bin/bash
# usage: tests.sh SEED — this study's PPO-stage best checkpoint of SEED on the other generator's 100 test
# episodes at temperature 0.4 (docs/results/throughput_windows/tests.sh with this study's folders).
exec bash docs/results/throughput_windows/tests.sh "$1" runs/studies/quickstart_fused_training_seeds \
  docs/results/fused_training runs/fused_seeds
