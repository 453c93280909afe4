#!/bin/bash
# usage: [OPT=sample_temperature TAG=temp HERE=docs/results/<folder> RUNS=runs/<dir>] test.sh VALUE SEED...
# Play the shipped recipe's five PPO-stage checkpoints (docs/results/quickstart_ema, runs/s33/ema0.98/seedS) with
# evaluation.OPT = VALUE (default OPT sample_done_offset) on the test episodes (200) and on the other generator's
# scenes (100); the result tables are copied to HERE as seedS_<list>_<TAG><VALUE>.md. 1 thread.
set -u
VAL=$1; shift
OPT=${OPT:-sample_done_offset}; TAG=${TAG:-offset}
HERE=${HERE:-docs/results/quickstart_stop_offset}; RUNS=${RUNS:-runs/s36}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd "$(dirname "$0")/../../.."
for S in "$@"; do
  D=runs/s33/ema0.98/seed$S
  BEST=$(ls $D/finetune/csv/version_0/checkpoints/best-*.ckpt)
  O=$RUNS/$TAG$VAL/seed$S; mkdir -p $O
  for LIST in test200 gen1_test100; do
    case $LIST in
      test200) ARGS="--model.evaluation.test_episodes_per_room_type 50";;
      gen1_test100) ARGS="--model.env.data_dir data/quickstart_seed1 --model.env.synth_scenes_per_type 3 --model.env.synth_seed 1";;
    esac
    .venv/bin/gmn test --config $D/finetune.yaml --ckpt_path $BEST --trainer.logger false --trainer.default_root_dir $O/$LIST \
      --model.evaluation.$OPT $VAL $ARGS > $O/$LIST.log 2>&1
    echo "seed $S $LIST rc=$?" >> $O/status
    cp $O/$LIST/test_results.md $HERE/seed${S}_${LIST}_$TAG$VAL.md
  done
done
