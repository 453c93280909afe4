#!/bin/bash
# usage: dagger_ema.sh DECAY SEED... — the shipped DAgger stage with algo.ema_decay DECAY (its training run is the
# study's bit for bit: the average never acts), then the shipped PPO stage from its best checkpoint; the best of
# each on all 192 val episodes. 1 thread.
set -u
DEC=$1; shift
export OMP_NUM_THREADS=1
cd /work/main
for S in "$@"; do
  D=runs/s34/dema$DEC/seed$S; mkdir -p $D
  sed -e "s#^seed_everything: 0#seed_everything: $S#" -e "s#runs/quickstart\$#$D/dagger#; s#runs/quickstart,#$D/dagger,#g; s#runs/quickstart #$D/dagger #g" configs/quickstart.yaml > $D/dagger.yaml
  sed -e "s#^seed_everything: 0#seed_everything: $S#" -e "s#runs/quickstart_finetune#$D/finetune#g" configs/quickstart_finetune.yaml > $D/finetune.yaml
  t0=$(date +%s)
  .venv/bin/gmn fit --config $D/dagger.yaml --model.algo.ema_decay $DEC > $D/dagger.log 2>&1
  echo "dagger rc=$? secs=$(( $(date +%s) - t0 ))" >> $D/status
  INIT=$(ls $D/dagger/csv/version_0/checkpoints/best-*.ckpt)
  .venv/bin/gmn test --config $D/dagger.yaml --ckpt_path $INIT --model.evaluation.split val --model.evaluation.test_episodes_per_room_type 48 > $D/dagger_val.log 2>&1
  echo "dagger val rc=$? best=$INIT" >> $D/status
  t0=$(date +%s)
  .venv/bin/gmn fit --config $D/finetune.yaml --model.algo.init_weights $INIT > $D/fit.log 2>&1
  echo "fit rc=$? secs=$(( $(date +%s) - t0 ))" >> $D/status
  BEST=$(ls $D/finetune/csv/version_0/checkpoints/best-*.ckpt)
  .venv/bin/gmn test --config $D/finetune.yaml --ckpt_path $BEST --model.evaluation.split val --model.evaluation.test_episodes_per_room_type 48 > $D/val.log 2>&1
  echo "val rc=$? best=$BEST" >> $D/status
done
