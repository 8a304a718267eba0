#!/usr/bin/env bash
# Training seeds of the networks behind Tables 5, 7 and 8 (issue 27, part 1): each shipped
# network trained again with other seeds, with the command and protocol that made it, selected
# the same way, and every selected network on the three full grids in the fast mode; then
# docs/results/seeds.{json,md}.
#
#   torque       checkpoints/torque.pt's protocol: c1, L2 0.5, M 40, 400 epochs, checkpoints
#                every 50, learned initial state; selected by sub2_val walks (fast)
#   position     checkpoints/position.pt's: c1, L2 0.05, M 199, --horizon 150:1000, 2600 epochs,
#                every 100, learned initial state; selected by sub2_val walks of NN + PID with
#                checkpoints/pid.json (fast)
#   replacement  checkpoints/pid_replacement.pt's: c1, L2 0, M 40, 600 epochs, every 50, zero
#                initial state; selected by sub2_val walks of NN + NN with the SHIPPED
#                checkpoints/position.pt (every NN + NN seed pairs its replacement with it)
#   EXTEND       one position seed (EXTEND_SEED, default the first of SEEDS) continued from its
#                2600 epochs to the paper's 4000, selected the same way over all 40 checkpoints
#
# Seed 0 of each network is the shipped one; its full-grid fast results are the committed
# docs/results/{torque,nn_pid,nn_nn}_{train,val,test}_full_fast.csv.
#
# Outputs:  runs/seeds/<network>_s<seed>/ (checkpoints, log.csv, eval/, selection.csv,
#           selected.pt, selected.json), docs/results/seeds/ (selection_<network>_s<seed>.csv,
#           selected_<network>_s<seed>.json, <network>_s<seed>_<grid>_fast.csv) and
#           docs/results/seeds.{json,md}.
# Needs:    data/torque.h5, data/position.h5 and data/pid.h5, built as the shipped networks'
#           were: `biped-mj datasets build --out data --splits train --no-pid`, then
#           `biped-mj datasets build --out data --splits train --only pid --pid-json
#           checkpoints/pid.json` (about 30 min on one core).
# Usage:    train/seeds.sh   (knobs: SEEDS ("1 2"), NETWORKS ("torque replacement position"),
#           EXTEND (1: continue one position seed to 4000 epochs; 0 skips), THREADS (1));
#           every step resumes: training from its checkpoints, selection and evaluations from
#           their results.
# Reduced:  SEEDS=1 NETWORKS=torque EPOCHS_TORQUE=100 train/seeds.sh
# Time here (2 CPU cores, one other job beside it, one thread): a torque seed ~17 min of
#           training and ~3 min of selection; a replacement seed ~15 + 5 min; a position seed
#           ~83 min + ~35 min (26 checkpoints); the 4000-epoch continuation ~45 + 20 min; each
#           full-grid fast evaluation 90-130 s per grid.
# Dry run:  DRY_RUN=1 train/seeds.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
seeds=${SEEDS:-1 2}
networks=${NETWORKS:-torque replacement position}
threads=${THREADS:-1}
extend=${EXTEND:-1}
extend_seed=${EXTEND_SEED:-${seeds%% *}}
res=docs/results/seeds
pid=(--pid-json checkpoints/pid.json)
run mkdir -p "$res" runs/seeds

# select DIR NAME PIPELINE ARGS...: selection on sub2_val (fast), records copied to docs/results
select_run() {
  local dir=$1 name=$2; shift 2
  run biped-mj eval --physics "$SELECT_PHYSICS" --threads "$threads" "$@" \
    --grids sub2_val --track none --final none
  run cp "$dir/selection.csv" "$res/selection_$name.csv"
  run cp "$dir/selected.json" "$res/selected_$name.json"
}

# full DIR NAME ARGS...: the selected network on the three full grids, fast mode
full() {
  local dir=$1 name=$2; shift 2
  for g in train val test; do
    run biped-mj eval --physics fast --threads "$threads" "$@" --grid "$g" \
      --out "$res/${name}_${g}_fast.csv"
  done
}

for net in $networks; do
  for s in $seeds; do
    case "$net" in
      torque)
        dir=runs/seeds/torque_s$s; name=torque_s$s
        run biped-mj train --threads "$threads" --quiet --scenario torque \
          --data data/torque.h5 --arch c1 --l2 0.5 --batch-size 40 \
          --epochs "${EPOCHS_TORQUE:-400}" --save-every 50 --initial-state learned \
          --seed "$s" --out "$dir"
        select_run "$dir" "$name" --pipeline torque --checkpoint "$dir" --select
        full "$dir" "$name" --pipeline torque --checkpoint "$dir/selected.pt" ;;
      replacement)
        dir=runs/seeds/replacement_s$s; name=replacement_s$s
        run biped-mj train --threads "$threads" --quiet --scenario pid --data data/pid.h5 \
          --arch c1 --l2 0 --batch-size 40 --epochs "${EPOCHS_REPLACEMENT:-600}" \
          --save-every 50 --seed "$s" --out "$dir"
        select_run "$dir" "$name" --pipeline nn+nn --checkpoint checkpoints/position.pt \
          --replacement "$dir" --select replacement
        full "$dir" "nn_nn_s$s" --pipeline nn+nn --checkpoint checkpoints/position.pt \
          --replacement "$dir/selected.pt" ;;
      position)
        dir=runs/seeds/position_s$s; name=position_s$s
        run biped-mj train --threads "$threads" --quiet --scenario position \
          --data data/position.h5 --arch c1 --l2 0.05 --batch-size 199 --horizon 150:1000 \
          --epochs "${EPOCHS_POSITION:-2600}" --save-every 100 --initial-state learned \
          --seed "$s" --out "$dir"
        select_run "$dir" "$name" --pipeline nn+pid --checkpoint "$dir" --select "${pid[@]}"
        full "$dir" "nn_pid_s$s" --pipeline nn+pid --checkpoint "$dir/selected.pt" "${pid[@]}"
        if [ "$extend" = 1 ] && [ "$s" = "$extend_seed" ]; then
          # the same run continued to 4000 epochs: a copy of its checkpoints and of their
          # selection results, so that only the new checkpoints are trained and judged
          ext=runs/seeds/position_s${s}_e4000; name=position_s${s}_e4000
          if [ ! -d "$ext" ]; then
            run mkdir -p "$ext"
            run cp -r "$dir"/ckpt_epoch*.pt "$dir/log.csv" "$dir/eval" "$ext/"
          fi
          run biped-mj train --threads "$threads" --quiet --scenario position \
            --data data/position.h5 --arch c1 --l2 0.05 --batch-size 199 \
            --horizon 150:1000 --epochs 4000 --save-every 100 --initial-state learned \
            --seed "$s" --out "$ext"
          select_run "$ext" "$name" --pipeline nn+pid --checkpoint "$ext" --select "${pid[@]}"
          full "$ext" "nn_pid_s${s}_e4000" --pipeline nn+pid --checkpoint "$ext/selected.pt" \
            "${pid[@]}"
        fi ;;
      *) echo "$(basename "$0"): NETWORKS are torque, replacement, position, got '$net'" >&2
         exit 2 ;;
    esac
  done
done
run biped-mj seeds --results docs/results --out docs/results/seeds.md
