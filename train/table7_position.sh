#!/usr/bin/env bash
# Tables 4 and 7, Figs. 13-14: the position controller (NN + PID, Configuration #1, 3 -> 4) over
# the paper's L2 x mini-batch grid, then the PID replacement (NN + NN: the LSTM against the
# feed-forward ablations of Table 4), each selected by validation walking success, and the
# tables beside the CPG on the same configurations.
#
# Outputs:  runs/position_l2-<L2>_m<M>/ and runs/pid_<arch>/ (checkpoints, log.csv, eval/,
#           selection.csv and .png = Fig. 13, selected.json), out/table7_position.md,
#           out/table4_replacement.md and the comparison maps (Fig. 14) in out/maps/.
# Needs:    data/position.h5 and data/pid.h5 (`biped-mj datasets build --out data --pid-gains
#           4524.6,519.6,235.9 --pid-rate 100 --pid-reference hold`, 41.6 min here; the PID
#           here is the one pid.h5 was recorded with) and, for the tables,
#           out/grids/cpg_mujoco_{train,val,test}.csv (that build with `--grid-results
#           out/grids`, or eval/table2_cpg_grids.sh).
# Usage:    train/table7_position.sh   (knobs: CELLS, ARCHS, EPOCHS, SAVE_EVERY, SELECT, FINAL,
#           PID_GAINS, POSITION = the position run the replacement is selected with)
# Reduced:  what fits in a 2-core session (see the README):
#   CELLS="0.05:199 0:199" EPOCHS=400 SELECT=sub2_val FINAL=sub2_train,sub2_val,sub2_test \
#       train/table7_position.sh
# Time here (2 CPU cores, no GPU; estimates from the README's "The neural controllers"):
#   full (8 position cells and 3 replacements, 2000 epochs, 20 checkpoints each judged on the
#   full val grid): 2-4 days. Per run: training 35-85 min (0.4-1.0 epochs/s; the curriculum's
#   1400 epochs took 27 min on one loaded core), 20 x 974 s on the val grid (one thread) and
#   about 1 h for the final three grids: about 7 h.
#   reduced (2 cells, 3 replacements, 400 epochs, quarter grids): 2-7 h; recorded selections on
#   sub2_val took 200-2600 s a run (docs/results/selected_{position,pid}_*.json).
# Physics:  the selection scans (and their --final sets) run in SELECT_PHYSICS (default fast,
#           docs/results/fast_mode.md); confirm a selected checkpoint in the exact mode with
#           `biped-mj eval --physics exact --checkpoint runs/<cell>/selected.pt --grid G`.
# Dry run:  DRY_RUN=1 train/table7_position.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
epochs=${EPOCHS:-2000}; every=${SAVE_EVERY:-100}
select=${SELECT:-val}; final=${FINAL:-train,val,test}
cells=${CELLS:-"0:40 0:199 0.005:40 0.005:199 0.05:40 0.05:199 0.5:40 0.5:199"}
archs=${ARCHS:-"c1 ffn3 ffn5"}
pid=(--pid-gains "${PID_GAINS:-4524.6,519.6,235.9}" --pid-rate 100 --pid-reference hold)
runs=()
for cell in $cells; do
  l2=${cell%%:*}; m=${cell##*:}
  dir="runs/position_l2-${l2}_m${m}"
  run biped-mj train --scenario position --data data/position.h5 --arch c1 --l2 "$l2" \
    --batch-size "$m" --epochs "$epochs" --save-every "$every" --out "$dir"
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline nn+pid --checkpoint "$dir" \
    --select --grids "$select" \
    --final "$final" "${pid[@]}"
  runs+=("$dir")
done
run biped-mj results "${runs[@]}" --cpg out/grids --out out/table7_position.md --maps out/maps
# the replacement is selected with the position network chosen above (the best of the cells is
# POSITION, default the paper's best cell)
position=${POSITION:-runs/position_l2-0.05_m199}
reps=()
for arch in $archs; do
  dir="runs/pid_${arch}"
  run biped-mj train --scenario pid --data data/pid.h5 --arch "$arch" --l2 0 \
    --batch-size 199 --epochs "$epochs" --save-every "$every" --out "$dir"
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline nn+nn --checkpoint "$position" \
    --replacement "$dir" --select replacement --grids "$select" --final "$final"
  reps+=("$dir")
done
run biped-mj results "${reps[@]}" --cpg out/grids --out out/table4_replacement.md --maps out/maps
