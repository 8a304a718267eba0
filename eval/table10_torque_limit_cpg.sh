#!/usr/bin/env bash
# Table 10 (CPG column): CPG success under a per-joint torque limit. The paper's limit is 25 % of
# the largest CPG torque on the training set: read that torque from data/torque.h5 with
# `biped-mj datasets info data/torque.h5`.
#
# Outputs:  out/torque_limit/cpg_<grid>_<LIMIT>.csv for the training, validation and test grids.
# Needs:    the project's environment (biped-mj on PATH, or .venv from `make test`); for the
#           paper's limit, data/torque.h5 (`biped-mj datasets build --out data`, 41.6 min here).
# Usage:    eval/table10_torque_limit_cpg.sh LIMIT_NM
# Reduced:  GRIDS=sub2_val eval/table10_torque_limit_cpg.sh LIMIT_NM   (225 runs)
# Time here (2 CPU cores, no GPU): estimate, not recorded: one three-grid CPG sweep, 25-45 min
#   (see eval/table2_cpg_grids.sh), less when the limit makes runs fall early. Reduced: 2-4 min.
# Dry run:  DRY_RUN=1 eval/table10_torque_limit_cpg.sh 30   (or --dry-run first).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
limit=${1:?give the torque limit in N m}
grids=${GRIDS:-"train val test"}
run mkdir -p out/torque_limit
for g in $grids; do
  run biped-mj grid --grid "$g" --torque-limit "$limit" \
    --out "out/torque_limit/cpg_${g}_${limit}.csv"
done
