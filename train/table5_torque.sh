#!/usr/bin/env bash
# Tables 3 and 5, Fig. 9: the torque controller (Configuration #1, 32 -> 6) trained over the
# paper's L2 x mini-batch grid, each run followed by the selection of its checkpoint by
# validation walking success, then Table 5 beside the CPG on the same configurations.
#
# Outputs:  runs/torque_l2-<L2>_m<M>/ per cell (checkpoints, log.csv, eval/, selection.csv and
#           .png = Fig. 9, selected.json), out/table5_torque.md and the comparison maps in
#           out/maps/.
# Needs:    data/torque.h5 (`biped-mj datasets build --out data`, 41.6 min here) and, for the
#           table, out/grids/cpg_mujoco_{train,val,test}.csv (written by that build with
#           `--grid-results out/grids`, or eval/table2_cpg_grids.sh).
# Usage:    train/table5_torque.sh   (knobs: CELLS="L2:M ...", EPOCHS, SAVE_EVERY, SELECT,
#           TRACK, FINAL, INITIAL_STATE=zero|learned, SEED, THREADS (default 0 = all cores);
#           a run resumes from its checkpoints,
#           an evaluation from its results). INITIAL_STATE=learned (runs/..._learned) trains
#           the LSTM's initial state with the weights (the start-up transient fix, beyond the
#           paper); zero is the paper's.
# Reduced:  what fits in a 2-core session (the README's Table 5 cells were run this way):
#   CELLS="0.5:199 0:199" EPOCHS=400 SELECT=sub2_val TRACK=none \
#       FINAL=sub2_train,sub2_val,sub2_test train/table5_torque.sh
# Time here (2 CPU cores, no GPU; estimates from docs/results.md, "The neural controllers"):
#   full (15 cells, 2000 epochs, 20 checkpoints each judged on the full val grid and tracked on
#   train and test): 1-2 weeks. Training runs at 0.4-1.0 epochs/s (33-83 min per cell, M = 1
#   about twice that); one checkpoint on the three full grids is about 1 h on one thread
#   (NN + PID took 1530 + 974 + 1134 s), i.e. 10-20 h of evaluation per cell.
#   reduced: 1-3 h (400 epochs: 7-17 min per cell; one checkpoint on sub2_val 120-520 s, the
#   recorded selections took 160-2640 s a run, docs/results/selected_torque_*.json).
# Physics:  the selection scans (and their --final sets) run in SELECT_PHYSICS (default fast,
#           docs/results/fast_mode.md); confirm a selected checkpoint in the exact mode with
#           `biped-mj eval --physics exact --checkpoint runs/<cell>/selected.pt --grid G`.
# Dry run:  DRY_RUN=1 train/table5_torque.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
epochs=${EPOCHS:-2000}; every=${SAVE_EVERY:-100}
select=${SELECT:-val}; track=${TRACK:-train,test}; final=${FINAL:-train,val,test}
initial=${INITIAL_STATE:-zero}; seed=${SEED:-0}
case "$initial" in zero) suffix="" ;; learned) suffix="_learned" ;; *)
  echo "$(basename "$0"): INITIAL_STATE must be zero or learned, got '$initial'" >&2; exit 2 ;;
esac
[ "$seed" = 0 ] || suffix="${suffix}_seed${seed}"
threads=(--threads "${THREADS:-0}")  # torch and MuJoCo threads; 1 to run two scripts side by side
cells=${CELLS:-"0:1 0:40 0:199 0.0005:1 0.0005:40 0.0005:199 0.005:1 0.005:40 0.005:199 0.05:1 0.05:40 0.05:199 0.5:1 0.5:40 0.5:199"}
runs=()
for cell in $cells; do
  l2=${cell%%:*}; m=${cell##*:}
  dir="runs/torque_l2-${l2}_m${m}${suffix}"
  run biped-mj train --scenario torque --data "${DATA:-data/torque.h5}" --arch c1 --l2 "$l2" \
    --batch-size "$m" --epochs "$epochs" --save-every "$every" --initial-state "$initial" \
    --seed "$seed" --out "$dir" "${threads[@]}"
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline torque --checkpoint "$dir" \
    --select --grids "$select" \
    --track "$track" --final "$final" "${threads[@]}"
  runs+=("$dir")
done
run biped-mj results "${runs[@]}" --cpg out/grids --out out/table5_torque.md --maps out/maps
