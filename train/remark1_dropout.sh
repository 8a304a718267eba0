#!/usr/bin/env bash
# Remark 1: dropout on the LSTM output (0.1 and 0.2) for the best torque cell and the best
# position cell, each selected by validation walking success as without dropout (the paper: no
# gain for the torque network, some for the position network).
#
# Outputs:  runs/torque_l2-<L2>_m<M><suffix>_drop<p>/ and runs/position_l2-<L2>_m<M><suffix>_drop<p>/
#           (checkpoints, log.csv, eval/, selection.csv/.png, selected.pt, selected.json); then
#           docs/results/remark1_dropout.{json,md}: each beside the run without dropout
#           (TORQUE_BASE, POSITION_BASE: the Table 5 / Table 7 runs of the shipped networks).
# Needs:    data/torque.h5 and data/position.h5 (`biped-mj datasets build --out data`);
#           checkpoints/pid.json (the PID NN + PID is judged with).
# Usage:    train/remark1_dropout.sh   (knobs: DROPOUTS ("0.1 0.2"), SCENARIOS ("torque
#           position"), EPOCHS / SAVE_EVERY (torque), POSITION_EPOCHS / POSITION_SAVE_EVERY,
#           SELECT, FINAL; the cells are those of checkpoints/torque.pt (L2 0.5, M 40, learned)
#           and checkpoints/position.pt (L2 0.05, M 199, --horizon 150:1000, learned); a run
#           resumes from its checkpoints, an evaluation from its results)
# Reduced:  what ran here: EPOCHS=100 SAVE_EVERY=25 POSITION_EPOCHS=300 POSITION_SAVE_EVERY=100
#           SELECT=sub2_val FINAL=sub2_train,sub2_test, with POSITION_BASE a copy of the position
#           run's checkpoints 100-300 (runs/position_l2-0.05_m199_learned_e300, selected the same
#           way), so that both position runs are compared over the same 300 epochs (the torque
#           cell peaked at epoch 50 of 400 without dropout)
# Time here (2 CPU cores, no GPU, shared by four jobs): the torque cell ~2.4 s per epoch, the
#   position cell ~1.9 s per epoch (its 2600 epochs took 83 min); one checkpoint on sub2_val in
#   the fast mode 30-90 s.
# Dry run:  DRY_RUN=1 train/remark1_dropout.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
select=${SELECT:-val}; final=${FINAL:-train,val,test}
runs=()
for p in ${DROPOUTS:-0.1 0.2}; do
  for scen in ${SCENARIOS:-torque position}; do
    case "$scen" in
      torque)
        dir="runs/torque_l2-0.5_m40_learned_drop${p}"
        run biped-mj train --scenario torque --data data/torque.h5 --arch c1 --l2 0.5 \
          --batch-size 40 --epochs "${EPOCHS:-400}" --save-every "${SAVE_EVERY:-50}" \
          --initial-state learned --dropout "$p" --out "$dir"
        run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline torque --checkpoint "$dir" \
          --select --grids "$select" --track none --final "$final" ;;
      position)
        dir="runs/position_l2-0.05_m199_learned_drop${p}"
        run biped-mj train --scenario position --data data/position.h5 --arch c1 --l2 0.05 \
          --batch-size 199 --horizon 150:1000 --epochs "${POSITION_EPOCHS:-2600}" \
          --save-every "${POSITION_SAVE_EVERY:-100}" --initial-state learned --dropout "$p" \
          --out "$dir"
        run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline nn+pid --checkpoint "$dir" \
          --select --grids "$select" --track none --final "$final" \
          --pid-json checkpoints/pid.json ;;
      *) echo "$(basename "$0"): SCENARIOS are torque, position, got '$scen'" >&2; exit 2 ;;
    esac
    runs+=("$dir")
  done
done
run biped-mj results "${TORQUE_BASE:-runs/torque_l2-0.5_m40_learned}" \
  "${POSITION_BASE:-runs/position_l2-0.05_m199_learned}" "${runs[@]}" --cpg docs/results \
  --json docs/results/remark1_dropout.json --table "Remark 1" --out docs/results/remark1_dropout.md
