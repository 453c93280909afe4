#!/bin/bash
# usage: tests.sh SEED [STUDY_OUT RESULTS_DIR RUNS_DIR] — the study's PPO-stage best checkpoint of SEED on the
# other generator's 100 test episodes (data/quickstart_seed1) at the shipped temperature 0.4; its own test on
# the 200 test episodes is runs/full/seedS/test_results.md. Table: seedS_gen1_test100_temp0.4.md in
# RESULTS_DIR. Defaults: this folder's study (runs/studies/quickstart_windows_seeds, docs/results/throughput_windows,
# runs/windows_seeds); docs/results/fused_training/tests.sh passes its own.
set -u
export OMP_NUM_THREADS=1
S=$1; STUDY=${2:-runs/studies/quickstart_windows_seeds}; HERE=${3:-docs/results/throughput_windows}
RUNS=${4:-runs/windows_seeds}
D=$STUDY/full/seed$S
BEST=$(ls $D/stage1/csv/version_0/checkpoints/best-*.ckpt)
O=$RUNS/seed$S/gen1_test100_temp0.4; mkdir -p $O
.venv/bin/gmn test --config $D/stage1.yaml --ckpt_path $BEST --trainer.logger false --trainer.default_root_dir $O \
  --model.env.data_dir data/quickstart_seed1 --model.env.synth_scenes_per_type 3 --model.env.synth_seed 1 > $O.log 2>&1
rc=$?
cp $O/test_results.md $HERE/seed${S}_gen1_test100_temp0.4.md
echo "seed $S gen1_test100 temp 0.4 rc=$rc"
