#!/usr/bin/env bash
# Table 10 (retrained columns): the torque network retrained on the training data with its
# torque targets clipped to the torque limit (M = 199, L2 = 0, 0.005, 0.05, 0.5), each selected
# by validation walking success UNDER the limit; then eval/table10_torque_limit.sh picks the
# selected checkpoints up as extra columns.
#
# Outputs:  data/torque_limit.h5 (torque.h5 with Tr1..Tr6 clipped), runs/torque_limit_l2-<L2>_m199/
#           (checkpoints, log.csv, eval/, selection.csv/.png, selected.pt, selected.json).
# Needs:    data/torque.h5 (`biped-mj datasets build --out data`, 41.6 min here) and the limits,
#           docs/results/robustness/10/limits.json (eval/table10_torque_limit.sh), given again as
#           LIMITS="l1,l2,l3,l4,l5,l6" (N m, the file's "limits") for the selection runs.
#           Not covered yet (see the issue-13 report): NN + PID's PID search under the limit
#           (`tune-pid --torque-limit` takes one value, not six) and NN + NN's replacement
#           retrained on PID data recorded under the limit (`datasets build` has no limit).
# Usage:    LIMITS=... train/table10_torque_limit.sh   (knobs: L2S, EPOCHS, SAVE_EVERY, SELECT,
#           FINAL; a run resumes from its checkpoints, an evaluation from its results)
# Reduced:  LIMITS=... L2S="0.05" EPOCHS=400 SELECT=sub2_val FINAL=none train/table10_torque_limit.sh
# Time here (2 CPU cores, no GPU; estimates): training ~3 s/epoch at M = 199, so 400 epochs
#   20 min per L2; selecting among 8 checkpoints on sub2_val 10-30 min per L2.
# Dry run:  DRY_RUN=1 train/table10_torque_limit.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
if [ "$DRY_RUN" = 1 ]; then limits=${LIMITS:-30,30,20,20,25,25}; else limits=${LIMITS:?give LIMITS=l1,...,l6 (N m)}; fi
epochs=${EPOCHS:-2000}; every=${SAVE_EVERY:-50}
select=${SELECT:-val}; final=${FINAL:-train,val,test}
run biped-mj datasets clip data/torque.h5 --limits docs/results/robustness/10/limits.json \
  --out data/torque_limit.h5
for l2 in ${L2S:-0 0.005 0.05 0.5}; do
  dir="runs/torque_limit_l2-${l2}_m199"
  run biped-mj train --scenario torque --data data/torque_limit.h5 --arch c1 --l2 "$l2" \
    --batch-size 199 --epochs "$epochs" --save-every "$every" --out "$dir"
  run biped-mj eval --pipeline torque --checkpoint "$dir" --select --grids "$select" \
    --final "$final" --torque-limit "$limits" --physics fast
done
