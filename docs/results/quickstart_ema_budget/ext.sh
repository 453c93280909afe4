#!/bin/bash
# usage: ext.sh SEED... — copy the ema0.98 PPO stage of each seed (102.4 k env steps) and resume it to
# 153.6 k, keep that checkpoint folder, then resume on to 204.8 k. 1 thread.
set -u
export OMP_NUM_THREADS=1
cd /work/main
for S in "$@"; do
  SRC=runs/s33/ema0.98/seed$S; D=runs/s34/ext/seed$S; rm -rf $D; mkdir -p $D
  cp -r $SRC/finetune $D/finetune
  sed -e "s#$SRC/finetune#$D/finetune#g" $SRC/finetune.yaml > $D/finetune.yaml
  CK=$D/finetune/csv/version_0/checkpoints
  for T in 153600 204800; do
    t0=$(date +%s)
    .venv/bin/gmn fit --config $D/finetune.yaml --ckpt_path $CK/last.ckpt --model.algo.init_weights $(ls runs/studies/quickstart_seeds/full/seed$S/stage0/csv/version_0/checkpoints/best-*.ckpt) --model.algo.ema_decay 0.98 --model.algo.total_env_steps $T > $D/fit$T.log 2>&1
    echo "fit $T rc=$? secs=$(( $(date +%s) - t0 ))" >> $D/status
    cp -r $CK $D/ckpt$T
  done
done
