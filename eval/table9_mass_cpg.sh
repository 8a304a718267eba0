#!/usr/bin/env bash
# Table 9 (CPG column): CPG success with every mass scaled up (x1.0 .. x1.2); the controllers
# are not retuned.
#
# Outputs:  out/mass/cpg_<grid>_m<scale>.csv, one per scale and grid.
# Needs:    only the project's environment (biped-mj on PATH, or .venv from `make test`).
# Usage:    eval/table9_mass_cpg.sh
# Reduced:  MASS_SCALES="1.0 1.2" GRIDS=sub2_val eval/table9_mass_cpg.sh   (2 x 225 runs)
# Time here (2 CPU cores, no GPU): estimate, not recorded: each scale is one three-grid CPG sweep
#   (25-45 min, see eval/table2_cpg_grids.sh), so the 5 scales take 2-4 h. The reduced example
#   above: 3-7 min.
# Dry run:  DRY_RUN=1 eval/table9_mass_cpg.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
scales=${MASS_SCALES:-"1.0 1.05 1.1 1.15 1.2"}
grids=${GRIDS:-"train val test"}
run mkdir -p out/mass
for s in $scales; do
  for g in $grids; do
    run biped-mj grid --grid "$g" --mass-scale "$s" --out "out/mass/cpg_${g}_m${s}.csv"
  done
done
