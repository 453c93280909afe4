#!/bin/bash
# usage: test.sh DIR SEED... — each seed's best PPO checkpoint of DIR on the 200 test episodes and on
# the other generator seed's 100 test episodes (1 thread)
set -u
R=$1; shift
export OMP_NUM_THREADS=1
for S in "$@"; do
  D=$R/seed$S
  BEST=$(ls $D/finetune/csv/version_0/checkpoints/best-*.ckpt)
  .venv/bin/gmn test --config $D/finetune.yaml --ckpt_path $BEST --model.evaluation.test_episodes_per_room_type 50 > $D/test200.log 2>&1
  echo "test200 rc=$?" >> $D/status
  .venv/bin/gmn test --config $D/finetune.yaml --ckpt_path $BEST --model.env.data_dir data/quickstart_seed1 --model.env.synth_scenes_per_type 3 --model.env.synth_seed 1 > $D/gen1.log 2>&1
  echo "gen1 rc=$?" >> $D/status
done
