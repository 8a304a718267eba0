#!/usr/bin/env bash
# Tables 4 and 7, Figs. 13-14: the position controller (NN + PID) over the paper's L2 x mini-batch
# grid, then the PID replacement (NN + NN: LSTM against the feed-forward ablations), each
# selected by validation walking success. Needs data/position.h5, data/pid.h5 and, for the
# tables, out/grids/cpg_mujoco_*.csv. The PID is the one pid.h5 was recorded with.
#
#   CELLS="0.05:199 0:199" EPOCHS=400 SELECT=sub2_val FINAL=sub2_train,sub2_val,sub2_test \
#       train/table7_position.sh                 # what fits in a 2-core session (see the README)
set -euo pipefail
epochs=${EPOCHS:-2000}; every=${SAVE_EVERY:-100}
select=${SELECT:-val}; final=${FINAL:-train,val,test}
cells=${CELLS:-"0:40 0:199 0.005:40 0.005:199 0.05:40 0.05:199 0.5:40 0.5:199"}
archs=${ARCHS:-"c1 ffn3 ffn5"}
pid=(--pid-gains "${PID_GAINS:-4524.6,519.6,235.9}" --pid-rate 100 --pid-reference hold)
runs=()
for cell in $cells; do
  l2=${cell%%:*}; m=${cell##*:}
  run="runs/position_l2-${l2}_m${m}"
  .venv/bin/biped-mj train --scenario position --data data/position.h5 --arch c1 --l2 "$l2" \
    --batch-size "$m" --epochs "$epochs" --save-every "$every" --out "$run"
  .venv/bin/biped-mj eval --pipeline nn+pid --checkpoint "$run" --select --grids "$select" \
    --final "$final" "${pid[@]}"
  runs+=("$run")
done
.venv/bin/biped-mj results "${runs[@]}" --cpg out/grids --out out/table7_position.md --maps out/maps
# the replacement is selected with the position network chosen above (the best of the cells is
# POSITION, default the paper's best cell)
position=${POSITION:-runs/position_l2-0.05_m199}
reps=()
for arch in $archs; do
  run="runs/pid_${arch}"
  .venv/bin/biped-mj train --scenario pid --data data/pid.h5 --arch "$arch" --l2 0 \
    --batch-size 199 --epochs "$epochs" --save-every "$every" --out "$run"
  .venv/bin/biped-mj eval --pipeline nn+nn --checkpoint "$position" --replacement "$run" \
    --select replacement --grids "$select" --final "$final"
  reps+=("$run")
done
.venv/bin/biped-mj results "${reps[@]}" --cpg out/grids --out out/table4_replacement.md --maps out/maps
