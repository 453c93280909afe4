#!/bin/bash
# usage: test.sh OFFSET SEED... — play the shipped recipe's five PPO-stage checkpoints (docs/results/quickstart_ema,
# runs/s33/ema0.98/seedS) with evaluation.sample_done_offset OFFSET on the test episodes (200) and on the other
# generator's scenes (100); the result tables are copied here. 1 thread.
set -u
OFF=$1; shift
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
HERE=docs/results/quickstart_stop_offset
cd "$(dirname "$0")/../../.."
for S in "$@"; do
  D=runs/s33/ema0.98/seed$S
  BEST=$(ls $D/finetune/csv/version_0/checkpoints/best-*.ckpt)
  O=runs/s36/stop$OFF/seed$S; mkdir -p $O
  for LIST in test200 gen1_test100; do
    case $LIST in
      test200) ARGS="--model.evaluation.test_episodes_per_room_type 50";;
      gen1_test100) ARGS="--model.env.data_dir data/quickstart_seed1 --model.env.synth_scenes_per_type 3 --model.env.synth_seed 1";;
    esac
    .venv/bin/gmn test --config $D/finetune.yaml --ckpt_path $BEST --trainer.logger false --trainer.default_root_dir $O/$LIST \
      --model.evaluation.sample_done_offset $OFF $ARGS > $O/$LIST.log 2>&1
    echo "seed $S $LIST rc=$?" >> $O/status
    cp $O/$LIST/test_results.md $HERE/seed${S}_${LIST}_offset$OFF.md
  done
done
