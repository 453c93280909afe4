#!/bin/bash
# usage: tests.sh SEED — the study's PPO-stage best checkpoint of SEED on the 200 test episodes at temperature 1 (its own test,
# at 0.4, is runs/full/seedS/test_results.md) and on the other generator's 100 at 0.4 and 1; tables: seedS_<list>_temp<T>.md
set -u
export OMP_NUM_THREADS=1
S=$1; D=runs/studies/quickstart_new_seeds/full/seed$S
BEST=$(ls $D/stage1/csv/version_0/checkpoints/best-*.ckpt)
for T in 1.0 0.4; do
  for LIST in test200 gen1_test100; do
    [ $LIST = test200 ] && [ $T = 0.4 ] && continue   # the study's own test
    case $LIST in
      test200) ARGS="--model.evaluation.test_episodes_per_room_type 50";;
      gen1_test100) ARGS="--model.env.data_dir data/quickstart_seed1 --model.env.synth_scenes_per_type 3 --model.env.synth_seed 1";;
    esac
    O=runs/newseeds/seed$S/${LIST}_temp$T; mkdir -p $O
    .venv/bin/gmn test --config $D/stage1.yaml --ckpt_path $BEST --trainer.logger false --trainer.default_root_dir $O \
      --model.evaluation.sample_temperature $T $ARGS > $O.log 2>&1
    echo "seed $S $LIST temp $T rc=$?" >> runs/newseeds/status
  done
done
