#!/usr/bin/env bash
# Table 10 (retrained columns), under the per-joint torque limit of
# docs/results/robustness/10/limits.json; then eval/table10_torque_limit.sh picks them up:
#   torque_l2-<L2>  the torque network retrained on the training data with its torque targets
#                   clipped to the limit (M = 199, L2 = 0, 0.005, 0.05, 0.5), each selected by
#                   validation walking success UNDER the limit;
#   nn+pid_limit    position.pt + the PID whose gains eq. 26 re-searches under the limit
#                   (`tune-pid --limits`; the paper found Kp, Ki, Kd = 4500, 0, 600);
#   nn+nn_limit     position.pt + the PID-replacement network retrained (c1, M = 199, L2 = 0) on
#                   PID data recorded under the limit with that PID, selected by validation
#                   walking success under the limit.
#
# Outputs:  data/torque_limit.h5 (torque.h5 with Tr1..Tr6 clipped), runs/torque_limit_l2-<L2>_m199/
#           (checkpoints, log.csv, eval/, selection.csv/.png, selected.pt, selected.json);
#           runs/pid_limit/pid.json (the tune-pid report: gains, rate, reference and the limit);
#           data/pid_limit.h5 (pid.h5 recorded under the limit, targets within it) and
#           runs/pid_replacement_limit_m<M>/ (checkpoints ... selected.pt, as above).
# Needs:    data/torque.h5 and data/position.h5 (`biped-mj datasets build --out data`, 41.6 min
#           here; its data/.build/ chunks let data/pid_limit.h5 reuse the CPG patterns instead of
#           simulating them again), checkpoints/position.pt, and the limits,
#           docs/results/robustness/10/limits.json (eval/table10_torque_limit.sh), given again as
#           LIMITS="l1,l2,l3,l4,l5,l6" (N m, the file's "limits") for the selection runs.
# Usage:    LIMITS=... train/table10_torque_limit.sh   (knobs: COLUMNS = any of torque nn+pid
#           nn+nn, default all three; L2S, EPOCHS, SAVE_EVERY, TORQUE_M (the torque networks'
#           mini-batch, default 199), REPLACEMENT_M / REPLACEMENT_EPOCHS / REPLACEMENT_EVERY
#           (the replacement's, default 199 / EPOCHS / SAVE_EVERY), THREADS (1), SELECT, FINAL,
#           INITIAL_STATE =
#           zero|learned (the retrained torque networks' initial LSTM state, default learned as
#           checkpoints/torque.pt); PID_PATTERNS, PID_SECONDS, PID_EVALUATIONS, PID_RATES,
#           PID_REFERENCES, PID_PHYSICS (the search, default 40 patterns x 10 s, 40 CMA-ES
#           evaluations, 100 Hz hold, SELECT_PHYSICS); PID_JSON = the PID recording
#           data/pid_limit.h5 (default runs/pid_limit/pid.json, the search's; its limit is
#           replaced by limits.json's); a run resumes from its checkpoints, an evaluation from
#           its results, the data set build from data/.build; SHIP=1 then copies the selected
#           networks, their records and selection tables to checkpoints/ and
#           docs/results/robustness/10/ under the names of Decision D9's limit,
#           torque_limit_d9_l2-<L2>.pt, pid_limit_d9.json and pid_replacement_limit_d9.pt,
#           where eval/table10_torque_limit.sh takes them; the shipped torque_limit_l2-<L2>.pt,
#           pid_limit.json and pid_replacement_limit.pt are those of the former limits)
# Reduced:  LIMITS=... L2S="0.05" EPOCHS=400 SELECT=sub2_val FINAL=none PID_PATTERNS=20 \
#             PID_SECONDS=5 PID_EVALUATIONS=12 train/table10_torque_limit.sh
# Time here (2 CPU cores, no GPU; estimates): training ~3 s/epoch at M = 199, so 400 epochs
#   20 min per network (L2 value or the replacement); selecting among 8 checkpoints on sub2_val
#   10-30 min per network; the PID search (fast physics, 1 + ~42 evaluations of 40 patterns x
#   10 s, at the ~0.36 s per 10-s run of the limits' CPG sweep) ~10 min, less as runs fall;
#   data/pid_limit.h5 from data/.build (the PID runs only, exact mode) at most the PID part of
#   the full build's 41.6 min. Measured on tiny sizes (2 patterns, 1 s, 2 epochs): tune-pid
#   10 s, the pid.h5 build 4 s, training 11 s, the replacement's selection 12 s.
# Committed: D9's limits (docs/results/robustness/10/limits.json): `LIMITS=<its limits>
#   COLUMNS=torque TORQUE_M=199 EPOCHS=200 SAVE_EVERY=50 SELECT=sub2_val FINAL=none`, then
#   `COLUMNS=nn+nn REPLACEMENT_M=199 REPLACEMENT_EPOCHS=1000 REPLACEMENT_EVERY=100
#   SELECT=sub2_val FINAL=none PID_JSON=docs/results/robustness/10/pid_limit_d9.json` (its
#   copy is checkpoints/pid_limit_d9.json; the former limits' runs used the same knobs),
#   then the cp lines of SHIP=1 (run by hand there). Measured here with two other jobs on the
#   2 cores: a torque network 348 s of training (200 epochs) and 30-50 s of selection, 27 min
#   for the four; the PID data under the limit 460 s (221 of 332 patterns walk), the
#   replacement 937 s of training and about 1 min of selection.
# Dry run:  DRY_RUN=1 train/table10_torque_limit.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
if [ "$DRY_RUN" = 1 ]; then limits=${LIMITS:-30,30,20,20,25,25}; else limits=${LIMITS:?give LIMITS=l1,...,l6 (N m)}; fi
limits_json=docs/results/robustness/10/limits.json
columns=" ${COLUMNS:-torque nn+pid nn+nn} "
epochs=${EPOCHS:-2000}; every=${SAVE_EVERY:-50}
torque_m=${TORQUE_M:-199}; replacement_m=${REPLACEMENT_M:-199}
replacement_epochs=${REPLACEMENT_EPOCHS:-$epochs}; replacement_every=${REPLACEMENT_EVERY:-$every}
threads=${THREADS:-1}
select=${SELECT:-val}; final=${FINAL:-train,val,test}
initial=${INITIAL_STATE:-learned}
case "$initial" in
  zero | learned) ;;
  *) echo "$(basename "$0"): INITIAL_STATE must be zero or learned, got '$initial'" >&2; exit 2 ;;
esac
for c in $columns; do
  case "$c" in
    torque | nn+pid | nn+nn) ;;
    *) echo "$(basename "$0"): COLUMNS are torque, nn+pid, nn+nn, got '$c'" >&2; exit 2 ;;
  esac
done

if [[ $columns == *" torque "* ]]; then  # torque_l2-<L2>: clipped targets
  run biped-mj datasets clip data/torque.h5 --limits "$limits_json" --out data/torque_limit.h5
  for l2 in ${L2S:-0 0.005 0.05 0.5}; do
    dir="runs/torque_limit_l2-${l2}_m${torque_m}"
    run biped-mj train --scenario torque --data data/torque_limit.h5 --arch c1 --l2 "$l2" \
      --batch-size "$torque_m" --epochs "$epochs" --save-every "$every" \
      --initial-state "$initial" --threads "$threads" --out "$dir"
    run biped-mj eval --pipeline torque --checkpoint "$dir" --select --grids "$select" \
      --final "$final" --torque-limit "$limits" --physics "$SELECT_PHYSICS" --threads "$threads"
  done
fi

if [[ $columns == *" nn+pid "* ]]; then  # nn+pid_limit: eq. 26 under the limit
  run biped-mj tune-pid --data data/position.h5 --limits "$limits_json" \
    --patterns "${PID_PATTERNS:-40}" --seconds "${PID_SECONDS:-10}" \
    --evaluations "${PID_EVALUATIONS:-40}" --rates "${PID_RATES:-100}" \
    --references "${PID_REFERENCES:-hold}" --physics "${PID_PHYSICS:-$SELECT_PHYSICS}" \
    --out runs/pid_limit/pid.json
fi

if [[ $columns == *" nn+nn "* ]]; then  # nn+nn_limit: the replacement on PID data under it
  run biped-mj datasets build --out data --splits train --only pid --out-pid data/pid_limit.h5 \
    --pid-json "${PID_JSON:-runs/pid_limit/pid.json}" --limits "$limits_json"
  dir=runs/pid_replacement_limit_m${replacement_m}
  run biped-mj train --scenario pid --data data/pid_limit.h5 --arch c1 --l2 0 \
    --batch-size "$replacement_m" --epochs "$replacement_epochs" \
    --save-every "$replacement_every" --threads "$threads" --out "$dir"
  run biped-mj eval --pipeline nn+nn --checkpoint checkpoints/position.pt --replacement "$dir" \
    --select replacement --grids "$select" --final "$final" --torque-limit "$limits" \
    --physics "$SELECT_PHYSICS" --threads "$threads"
fi

if [ "${SHIP:-0}" = 1 ]; then  # the selected networks and the PID become the shipped ones
  res=docs/results/robustness/10
  if [[ $columns == *" torque "* ]]; then
    for l2 in ${L2S:-0 0.005 0.05 0.5}; do
      dir="runs/torque_limit_l2-${l2}_m${torque_m}"
      run cp "$dir/selected.pt" "checkpoints/torque_limit_d9_l2-${l2}.pt"
      run cp "$dir/selected.json" "checkpoints/torque_limit_d9_l2-${l2}.json"
      run cp "$dir/selection.csv" "$res/selection_torque_limit_d9_l2-${l2}.csv"
    done
  fi
  if [[ $columns == *" nn+pid "* ]]; then
    run cp runs/pid_limit/pid.json checkpoints/pid_limit_d9.json
  fi
  if [[ $columns == *" nn+nn "* ]]; then
    dir=runs/pid_replacement_limit_m${replacement_m}
    run cp "$dir/selected.pt" checkpoints/pid_replacement_limit_d9.pt
    run cp "$dir/selected.json" checkpoints/pid_replacement_limit_d9.json
    run cp "$dir/selection.csv" "$res/selection_pid_replacement_limit_d9.csv"
  fi
fi
