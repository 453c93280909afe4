#!/bin/bash
# usage: lever.sh NAME "EXTRA ARGS" SEED... — the shipped recipe (DAgger stage, then the PPO stage from its best
# checkpoint) with EXTRA ARGS added to both stages; the best of each played on all 192 val episodes. 1 thread.
# Runs go to ${RUNS:-runs/s35}/NAME/seedS (docs/results/quickstart_more_scenes ran it with RUNS=runs/s36).
set -u
NAME=$1; EXTRA=$2; shift 2
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
for S in "$@"; do
  D=${RUNS:-runs/s35}/$NAME/seed$S; mkdir -p $D
  sed -e "s#^seed_everything: 0#seed_everything: $S#" -e "s#runs/quickstart\$#$D/dagger#; s#runs/quickstart,#$D/dagger,#g; s#runs/quickstart #$D/dagger #g" configs/quickstart.yaml > $D/dagger.yaml
  sed -e "s#^seed_everything: 0#seed_everything: $S#" -e "s#runs/quickstart_finetune#$D/finetune#g" configs/quickstart_finetune.yaml > $D/finetune.yaml
  t0=$(date +%s)
  .venv/bin/gmn fit --config $D/dagger.yaml $EXTRA > $D/dagger.log 2>&1
  echo "dagger rc=$? secs=$(( $(date +%s) - t0 ))" >> $D/status
  INIT=$(ls $D/dagger/csv/version_0/checkpoints/best-*.ckpt)
  .venv/bin/gmn test --config $D/dagger.yaml $EXTRA --ckpt_path $INIT --model.evaluation.split val --model.evaluation.test_episodes_per_room_type 48 > $D/dagger_val.log 2>&1
  echo "dagger val rc=$? best=$INIT" >> $D/status
  t0=$(date +%s)
  .venv/bin/gmn fit --config $D/finetune.yaml $EXTRA --model.algo.init_weights $INIT > $D/fit.log 2>&1
  echo "fit rc=$? secs=$(( $(date +%s) - t0 ))" >> $D/status
  BEST=$(ls $D/finetune/csv/version_0/checkpoints/best-*.ckpt)
  .venv/bin/gmn test --config $D/finetune.yaml $EXTRA --ckpt_path $BEST --model.evaluation.split val --model.evaluation.test_episodes_per_room_type 48 > $D/val.log 2>&1
  echo "val rc=$? best=$BEST" >> $D/status
done
