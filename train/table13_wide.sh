#!/usr/bin/env bash
# Table 13 (Remark 2): the torque, position and PID-replacement networks trained on the data of
# the retuned (`wide`) CPG, each with its shipped network's settings, selected by validation
# walking success as the others, and compared with that CPG on the same configurations.
#
# Outputs:  data_wide/{torque,position,pid}.h5 (the wide CPG's training patterns; the PID data
#           set from checkpoints/pid.json's PID on them); runs/wide_torque_l2-0.5_m40_learned/,
#           runs/wide_position_l2-0.05_m199_learned/, runs/wide_pid_c1/ (checkpoints, log.csv,
#           eval/, selection.csv/.png, selected.pt/.json); docs/results/table13_wide.{json,md}.
# Needs:    docs/results/cpg_wide_{train,val,test}.csv (eval/remark2_wide.sh) and
#           checkpoints/pid.json.
# Usage:    train/table13_wide.sh
# Knobs:    TORQUE_EPOCHS (400), TORQUE_EVERY (50), TORQUE_L2 (0.5), TORQUE_M (40), TORQUE_RUN
#           (its run directory), POSITION_EPOCHS (2600), POSITION_EVERY (100), PID_EPOCHS
#           (400), PID_EVERY (50), SELECT (sub2_val), FINAL (sub2_train,sub2_test), THREADS
#           (torch and MuJoCo threads of each training and evaluation; 0 = all cores, the
#           default; 1 to run two steps side by side), STEPS (a subset of "data torque
#           position pid nn+nn table", all by default: pid trains the replacement, nn+nn
#           selects it with the selected position network). Every step resumes: the build
#           from its chunks, a training from its checkpoints, an evaluation from its results.
# Reduced:  what ran here (docs/results.md, Table 13), with THREADS=1 and two steps at a time:
#           STEPS=data train/table13_wide.sh;
#           STEPS=torque TORQUE_EPOCHS=100 TORQUE_EVERY=25 (the selected cell), and for a finer
#           scan and two other cells TORQUE_EPOCHS=50 TORQUE_EVERY=5
#           TORQUE_RUN=runs/wide_torque_l2-0.5_m40_learned_e5, TORQUE_M=199 TORQUE_EPOCHS=200
#           TORQUE_EVERY=20, TORQUE_L2=0.05 TORQUE_EPOCHS=200 TORQUE_EVERY=25;
#           STEPS=position POSITION_EPOCHS=1000 (run to 500 first, then resumed);
#           STEPS=pid PID_EVERY=100; then STEPS=nn+nn; then STEPS=table.
# Time here (2 CPU cores, no GPU, 2-3 jobs at a time): the build 2788 s (exact physics, the
#   training split: 1240 configurations x 10 s, then the PID on the 731 patterns); training
#   2.1 s per epoch for the torque network at M 40, 1.5-3.2 s for the position network (its
#   curriculum: 1000 epochs in about 35 min), 4.4 s for the replacement (400 epochs in 27
#   min); one checkpoint on sub2_val in the fast mode 20-60 s.
# Physics:  data in PHYSICS (default exact, the paper's model); selection scans and their final
#           sets in SELECT_PHYSICS (default fast).
# Dry run:  DRY_RUN=1 train/table13_wide.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
select=${SELECT:-sub2_val}; final=${FINAL:-sub2_train,sub2_test}
steps=" ${STEPS:-data torque position pid nn+nn table} "
for s in $steps; do
  case "$s" in data | torque | position | pid | nn+nn | table) ;; *)
    echo "$(basename "$0"): STEPS are data, torque, position, pid, nn+nn, table; got '$s'" >&2
    exit 2 ;;
  esac
done
torque_l2=${TORQUE_L2:-0.5}; torque_m=${TORQUE_M:-40}
torque=${TORQUE_RUN:-runs/wide_torque_l2-${torque_l2}_m${torque_m}_learned}
position="runs/wide_position_l2-0.05_m199_learned"
replacement="runs/wide_pid_c1"
has() { [[ "$steps" == *" $1 "* ]]; }
threads=(--threads "${THREADS:-0}")

if has data; then
  # (no PHYSICS_ARGS: the data sets are recorded in the exact mode only)
  run biped-mj datasets build --out data_wide --splits train --cpg-preset wide \
    --pid-json checkpoints/pid.json
fi
if has torque; then
  run biped-mj train --scenario torque --data data_wide/torque.h5 --arch c1 --l2 "$torque_l2" \
    --batch-size "$torque_m" --epochs "${TORQUE_EPOCHS:-400}" --save-every "${TORQUE_EVERY:-50}" \
    --initial-state learned --out "$torque" "${threads[@]}"
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline torque --checkpoint "$torque" \
    --select --grids "$select" --track none --final "$final" "${threads[@]}"
fi
if has position; then
  run biped-mj train --scenario position --data data_wide/position.h5 --arch c1 --l2 0.05 \
    --batch-size 199 --horizon 150:1000 --epochs "${POSITION_EPOCHS:-2600}" \
    --save-every "${POSITION_EVERY:-100}" --initial-state learned --out "$position" \
    "${threads[@]}"
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline nn+pid --checkpoint "$position" \
    --select --grids "$select" --final "$final" --pid-json checkpoints/pid.json "${threads[@]}"
fi
if has pid; then
  run biped-mj train --scenario pid --data data_wide/pid.h5 --arch c1 --l2 0 \
    --batch-size 199 --epochs "${PID_EPOCHS:-400}" --save-every "${PID_EVERY:-50}" \
    --out "$replacement" "${threads[@]}"
fi
if has nn+nn; then  # the replacement selected with the selected position network
  run biped-mj eval --physics "$SELECT_PHYSICS" --pipeline nn+nn \
    --checkpoint "$position/selected.pt" --replacement "$replacement" --select replacement \
    --grids "$select" --final "$final" "${threads[@]}"
fi
if has table; then
  run biped-mj results "$torque" "$position" "$replacement" --cpg docs/results \
    --cpg-preset wide --json docs/results/table13_wide.json --table "Table 13" \
    --out docs/results/table13_wide.md --maps docs/figures/nn
fi
