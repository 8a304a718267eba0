#!/usr/bin/env bash
# The network tables (Tables 5, 7 and the NN + NN row) beside the CPG on the same configurations,
# the comparison maps (Figs. 11, 14) and the selection plots (Figs. 9, 13), from runs selected with
# `biped-mj eval --select` (train/table5_torque.sh, train/table7_position.sh).
# Usage: eval/nn_results.sh [OUT_RESULTS=docs/results] [OUT_FIGURES=docs/figures/nn]
set -euo pipefail
res=${1:-docs/results}; fig=${2:-docs/figures/nn}
mkdir -p "$res" "$fig"
have() { for r in "$@"; do [ -f "$r/selected.json" ] && echo "$r"; done; }
torque=$(have runs/torque_l2-*_m*)
position=$(have runs/position_l2-*_m*)
replacement=$(have runs/pid_*)
[ -n "$torque" ] && .venv/bin/biped-mj results $torque --out "$res/table5_torque.md" --maps "$fig"
[ -n "$position" ] && .venv/bin/biped-mj results $position --out "$res/table7_position.md" --maps "$fig"
[ -n "$replacement" ] && .venv/bin/biped-mj results $replacement --out "$res/table8_nn_nn.md" --maps "$fig"
for r in $torque $position $replacement; do
  n=$(basename "$r")
  cp "$r/selection.csv" "$res/selection_$n.csv"
  cp "$r/selection.png" "$fig/selection_$n.png"
  cp "$r/selected.json" "$res/selected_$n.json"
done
