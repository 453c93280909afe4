#!/bin/bash
# usage: ema.sh DECAY SEED... — the shipped PPO stage from the study's DAgger best of each seed, with
# algo.ema_decay DECAY, 1 thread; then its best checkpoint on all 192 val episodes.
set -u
DEC=$1; shift
export OMP_NUM_THREADS=1
for S in "$@"; do
  D=runs/s33/ema$DEC/seed$S; mkdir -p $D
  sed -e "s#^seed_everything: 0#seed_everything: $S#" -e "s#runs/quickstart_finetune#$D/finetune#g" configs/quickstart_finetune.yaml > $D/finetune.yaml
  INIT=$(ls runs/studies/quickstart_seeds/full/seed$S/stage0/csv/version_0/checkpoints/best-*.ckpt)
  t0=$(date +%s)
  .venv/bin/gmn fit --config $D/finetune.yaml --model.algo.init_weights $INIT --model.algo.ema_decay $DEC > $D/fit.log 2>&1
  echo "fit rc=$? secs=$(( $(date +%s) - t0 ))" >> $D/status
  BEST=$(ls $D/finetune/csv/version_0/checkpoints/best-*.ckpt)
  .venv/bin/gmn test --config $D/finetune.yaml --ckpt_path $BEST --model.evaluation.split val --model.evaluation.test_episodes_per_room_type 48 > $D/val.log 2>&1
  echo "val rc=$? best=$BEST" >> $D/status
done
