#!/usr/bin/env bash
# Tables 5, 7 and 8 (row 0: NN + NN) with each selected network beside the CPG on the same
# configurations, the comparison maps (Figs. 11 and 14) and the selection plots (Figs. 9 and 13),
# from the runs that `biped-mj eval --select` has selected (train/table5_torque.sh,
# train/table7_position.sh). Runs without a selected.json are skipped.
#
# Outputs:  RESULTS/table5_torque.md, table7_position.md, table8_nn_nn.md and, per run,
#           RESULTS/selection_<run>.csv and selected_<run>.json; FIGURES/<run>_<set>.png (maps)
#           and FIGURES/selection_<run>.png. Defaults: RESULTS=docs/results,
#           FIGURES=docs/figures/nn (the committed copies).
# Needs:    runs/torque_l2-*_m*, runs/position_l2-*_m*, runs/pid_* with selected.json (the
#           train/ scripts) and out/grids/cpg_mujoco_{train,val,test}.csv
#           (eval/table2_cpg_grids.sh, or `biped-mj datasets build --grid-results out/grids`).
# Usage:    eval/nn_results.sh [RESULTS] [FIGURES]
# Reduced:  it is already small: it reads results and simulates nothing.
# Time here (2 CPU cores, no GPU): a minute or two (estimate, not recorded: reading CSVs and
#   drawing a few maps per run).
# Dry run:  DRY_RUN=1 eval/nn_results.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
res=${1:-docs/results}; fig=${2:-docs/figures/nn}
# the run directories among "$@" that hold a selection
have() { for r in "$@"; do if [ -f "$r/selected.json" ]; then echo "$r"; fi; done; }
mapfile -t torque < <(have runs/torque_l2-*_m*)
mapfile -t position < <(have runs/position_l2-*_m*)
mapfile -t replacement < <(have runs/pid_*)
run mkdir -p "$res" "$fig"
table() {  # table OUT RUN...: one table, when there are runs
  local out=$1; shift
  if [ $# -gt 0 ]; then run biped-mj results "$@" --out "$out" --maps "$fig"; fi
}
table "$res/table5_torque.md" "${torque[@]}"
table "$res/table7_position.md" "${position[@]}"
table "$res/table8_nn_nn.md" "${replacement[@]}"
for r in "${torque[@]}" "${position[@]}" "${replacement[@]}"; do
  n=$(basename "$r")
  run cp "$r/selection.csv" "$res/selection_$n.csv"
  run cp "$r/selection.png" "$fig/selection_$n.png"
  run cp "$r/selected.json" "$res/selected_$n.json"
done
