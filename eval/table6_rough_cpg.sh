#!/usr/bin/env bash
# Table 6 and Fig. 12 (CPG column): CPG success against the paper's roughness multipliers
# (0 .. 0.04 m), fixed terrain seed, on the training, validation and test grids.
#
# Outputs:  out/rough/cpg_<grid>_r<roughness>.csv, one per multiplier and grid.
# Needs:    only the project's environment (biped-mj on PATH, or .venv from `make test`).
# Usage:    eval/table6_rough_cpg.sh
# Reduced:  ROUGHNESS="0 0.01 0.04" GRIDS=sub2_val eval/table6_rough_cpg.sh   (3 x 225 runs)
# Time here (2 CPU cores, no GPU): estimate, not recorded: each multiplier is one three-grid CPG
#   sweep (25-45 min, see eval/table2_cpg_grids.sh), so the 9 multipliers take 4-7 h; rough
#   ground makes more runs fall early (early exit), so expect the lower end. The reduced example
#   above: 5-10 min.
# Dry run:  DRY_RUN=1 eval/table6_rough_cpg.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
roughness=${ROUGHNESS:-"0 0.001 0.002 0.005 0.01 0.015 0.02 0.03 0.04"}
grids=${GRIDS:-"train val test"}
run mkdir -p out/rough
for r in $roughness; do
  for g in $grids; do
    run biped-mj grid --grid "$g" --roughness "$r" --out "out/rough/cpg_${g}_r${r}.csv"
  done
done
