#!/usr/bin/env bash
# Table 5 / Fig. 9: the torque controller (Configuration #1) over the paper's L2 x mini-batch grid,
# each run followed by selection of its checkpoint by validation walking success.
# Needs data/torque.h5 (biped-mj datasets build) and, for the table, out/grids/cpg_mujoco_*.csv.
#
#   train/table5_torque.sh                       # every cell, 2000 epochs, full grids (days here)
#   CELLS="0.5:199 0:199" EPOCHS=400 SELECT=sub2_val TRACK=none FINAL=sub2_train,sub2_val,sub2_test \
#       train/table5_torque.sh                   # what fits in a 2-core session (see the README)
set -euo pipefail
epochs=${EPOCHS:-2000}; every=${SAVE_EVERY:-100}
select=${SELECT:-val}; track=${TRACK:-train,test}; final=${FINAL:-train,val,test}
cells=${CELLS:-"0:1 0:40 0:199 0.0005:1 0.0005:40 0.0005:199 0.005:1 0.005:40 0.005:199 0.05:1 0.05:40 0.05:199 0.5:1 0.5:40 0.5:199"}
runs=()
for cell in $cells; do
  l2=${cell%%:*}; m=${cell##*:}
  run="runs/torque_l2-${l2}_m${m}"
  .venv/bin/biped-mj train --scenario torque --data data/torque.h5 --arch c1 --l2 "$l2" \
    --batch-size "$m" --epochs "$epochs" --save-every "$every" --out "$run"
  .venv/bin/biped-mj eval --pipeline torque --checkpoint "$run" --select --grids "$select" \
    --track "$track" --final "$final"
  runs+=("$run")
done
.venv/bin/biped-mj results "${runs[@]}" --cpg out/grids --out out/table5_torque.md --maps out/maps
