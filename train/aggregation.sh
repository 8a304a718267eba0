#!/usr/bin/env bash
# Beyond Table 5: aggregation rounds for the torque network (issue 16, item 3; an option that
# never replaces the paper-faithful network): DAgger with the CPG as the shadow teacher, and
# DART-style noise injection, each round evaluated beside round 0 on the quarter grids.
#
# Outputs:  runs/torque_dagger/ (aggregate.json, round_<r>/{data.h5, ckpt_epoch*.pt, log.csv,
#           eval/, selection.csv, selected.pt, selected.json}), runs/torque_dart/ (the same,
#           noise injection), out/aggregation/<run>_<round>_<grid>.csv (the evaluations) and
#           out/aggregation/table.md (each beside the CPG on the same configurations).
# Needs:    data/torque.h5 (`biped-mj datasets build --out data`) and ROUND0 (default
#           checkpoints/torque.pt, the selected Configuration #1, L2 = 0.5, M = 199).
# Usage:    train/aggregation.sh   (knobs: DATA, ROUND0, ROUNDS, EPOCHS per round, SAVE_EVERY,
#           STRIDE (every STRIDE-th training pattern is rolled out), SELECT (selection sets,
#           fast physics; default none), THREADS (torch threads, default 1), GRIDS (evaluation
#           grids), NOISE (N m, the DART run; 0 skips it), DART_ROUNDS)
# Measured: docs/results/aggregation.md ran DATA=out/torque_train.h5 STRIDE=6 EPOCHS=40
#           SAVE_EVERY=20 (the default epochs and stride were not run).
# Reduced:  ROUNDS=1 EPOCHS=50 STRIDE=8 NOISE=0 train/aggregation.sh
# Time here (2 CPU cores, no GPU, shared by 4-6 jobs): rollouts ~5 s per configuration (10 s,
#   exact physics), training ~2.3 s per epoch at M = 199 on one thread (10-40 s on two threads
#   of a loaded machine: keep THREADS=1), a fast sub2_val or sub2_test evaluation 40-65 s.
# Dry run:  DRY_RUN=1 train/aggregation.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
round0=${ROUND0:-checkpoints/torque.pt}; data=${DATA:-data/torque.h5}
rounds=${ROUNDS:-2}; epochs=${EPOCHS:-100}; every=${SAVE_EVERY:-25}; stride=${STRIDE:-4}
select=${SELECT:-}; grids=${GRIDS:-sub2_val sub2_test}; threads=${THREADS:-1}
noise=${NOISE:-10}; dart_rounds=${DART_ROUNDS:-1}
common=(--scenario torque --data "$data" --aggregate-from "$round0" --l2 0.5
        --batch-size 199 --round-epochs "$epochs" --save-every "$every"
        --aggregate-stride "$stride" --seed 0 --threads "$threads")
# no selection by default: each round's network is its last checkpoint, so that sub2_val and
# sub2_test are both held out (round 0 was selected on sub2_val)
if [ -n "$select" ]; then common+=(--aggregate-select "$select"); fi
run biped-mj train "${common[@]}" --aggregate "$rounds" --beta 0 --out runs/torque_dagger
runs=("torque_dagger:$rounds")
if [ "$noise" != 0 ]; then
  run biped-mj train "${common[@]}" --aggregate "$dart_rounds" --beta 1 --noise "$noise" \
    --out runs/torque_dart
  runs+=("torque_dart:$dart_rounds")
fi
run mkdir -p out/aggregation
first=0; files=()
for entry in "${runs[@]}"; do
  name=${entry%%:*}; n=${entry##*:}
  # round 0 is the same network (ROUND0) in every run: evaluated once, in the first
  for ((r = first; r <= n; r++)); do
    rd=$(printf "round_%02d" "$r")
    for g in $grids; do
      run biped-mj eval --pipeline torque --checkpoint "runs/$name/$rd/selected.pt" --grid "$g" \
        --physics fast --out "out/aggregation/${name}_${rd}_${g}.csv"
      files+=("${name#torque_} $rd=out/aggregation/${name}_${rd}_${g}.csv")
    done
  done
  first=1
done
run biped-mj results --cpg docs/results --files "${files[@]}" --out out/aggregation/table.md
