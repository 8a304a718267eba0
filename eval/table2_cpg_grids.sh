#!/usr/bin/env bash
# Table 2 and Fig. 11 (CPG part): the CPG (Taga's values) on the paper's training, validation and
# test grids, 10 s per configuration, the paper's success test; optionally with the NumPy
# reference engine instead of MuJoCo (the engine-agreement columns of the README's table).
#
# Outputs:  out/grids/cpg_<engine>_<grid>.csv (one verdict per configuration) and .png (success
#           map, as Fig. 11), for <grid> in $GRIDS. The mujoco CSVs are what `biped-mj results`
#           (eval/nn_results.sh, train/*.sh) compares the networks with.
# Needs:    only the project's environment (biped-mj on PATH, or .venv from `make test`).
# Usage:    eval/table2_cpg_grids.sh [mujoco|reference]
# Reduced:  GRIDS="sub2_train sub2_val sub2_test" eval/table2_cpg_grids.sh   (quarter grids:
#           320/225/240 configurations instead of 1240/900/930), or GRIDS=val for one grid.
# Time here (2 CPU cores, no GPU):
#   mujoco, full grids: 25-45 min. Estimate from the README's "Speed" (training grid 9.7-11.3 min
#     on a quiet machine) scaled to the 3070 configurations; the same three-grid sweep took
#     41.6 min inside `biped-mj datasets build` with other jobs on the cores (README "Data sets").
#   mujoco, quarter grids: 6-10 min (estimate, same scaling).
#   reference: 17 min recorded for the three quarter grids (wall_seconds 223 + 460 + 320 s in
#     docs/results/cpg_reference_sub2_*.csv); full grids about 65 min (estimate, x3.9).
# Dry run:  DRY_RUN=1 eval/table2_cpg_grids.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
engine=${1:-mujoco}
grids=${GRIDS:-"train val test"}
run mkdir -p out/grids
for g in $grids; do
  run biped-mj grid "${PHYSICS_ARGS[@]}" --grid "$g" --engine "$engine" \
    --out "out/grids/cpg_${engine}_${g}.csv" --map "out/grids/cpg_${engine}_${g}.png"
done
