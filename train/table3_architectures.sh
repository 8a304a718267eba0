#!/usr/bin/env bash
# Table 3: the five torque architectures (Configurations #1-#5: c1 = LSTM 50, c2 = two LSTM 50
# layers, c3 / c4 = LSTM 50 - tanh 10 / 100 - LSTM 50, c5 = LSTM 150), each trained with the
# selected Table 5 cell's settings and selected by validation walking success, then compared by
# approximation error and walking success.
#
# Outputs:  runs/torque_<arch>_l2-<L2>_m<M><suffix>/ per architecture (checkpoints, log.csv,
#           eval/, selection.csv/.png, selected.pt, selected.json); c1 is the Table 5 run
#           runs/torque_l2-<L2>_m<M><suffix>/ itself (not trained again, its selected epoch
#           judged on the FINAL sets too); then docs/results/table3_architectures.{json,md}
#           (one row per architecture and set, beside the CPG on the same configurations).
# Needs:    data/torque.h5 (`biped-mj datasets build --out data`).
# Usage:    train/table3_architectures.sh   (knobs: ARCHS (default "c2 c3 c4 c5"), L2 (0.5), M
#           (40), INITIAL_STATE (learned), EPOCHS, SAVE_EVERY, SELECT, FINAL, SEED; the defaults
#           are checkpoints/torque.pt's cell; a run resumes from its checkpoints, an evaluation
#           from its results)
# Reduced:  what ran here: EPOCHS=100 SAVE_EVERY=25 SELECT=sub2_val FINAL=none
#           train/table3_architectures.sh   (the c1 cell peaked at epoch 50 of 400)
# Time here (2 CPU cores, no GPU, shared by four jobs): c1 trains at ~2.4 s per epoch at M = 40;
#   c2 and c4 about twice that, c5 (three times the weights) about three times; one checkpoint
#   on sub2_val in the fast mode 30-60 s. EPOCHS=100: 5-15 min per architecture.
# Dry run:  DRY_RUN=1 train/table3_architectures.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
epochs=${EPOCHS:-400}; every=${SAVE_EVERY:-50}
select=${SELECT:-val}; final=${FINAL:-train,val,test}
l2=${L2:-0.5}; m=${M:-40}; initial=${INITIAL_STATE:-learned}; seed=${SEED:-0}
case "$initial" in zero) suffix="" ;; learned) suffix="_learned" ;; *)
  echo "$(basename "$0"): INITIAL_STATE must be zero or learned, got '$initial'" >&2; exit 2 ;;
esac
[ "$seed" = 0 ] || suffix="${suffix}_seed${seed}"
base="runs/torque_l2-${l2}_m${m}${suffix}"
run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline torque --checkpoint "$base" \
  --select --grids "$select" --track none --final "$final"
runs=("$base")
for arch in ${ARCHS:-c2 c3 c4 c5}; do
  case "$arch" in c1 | c2 | c3 | c4 | c5) ;; *)
    echo "$(basename "$0"): ARCHS are c1 .. c5, got '$arch'" >&2; exit 2 ;;
  esac
  dir="runs/torque_${arch}_l2-${l2}_m${m}${suffix}"
  run biped-mj train --scenario torque --data "${DATA:-data/torque.h5}" --arch "$arch" \
    --l2 "$l2" --batch-size "$m" --epochs "$epochs" --save-every "$every" \
    --initial-state "$initial" --seed "$seed" --out "$dir"
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline torque --checkpoint "$dir" \
    --select --grids "$select" --track none --final "$final"
  runs+=("$dir")
done
run biped-mj results "${runs[@]}" --cpg docs/results --json docs/results/table3_architectures.json \
  --table "Table 3" --out docs/results/table3_architectures.md
