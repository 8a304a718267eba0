#!/usr/bin/env bash
# Table 10's limit (issue 27, part 3): the CPG under every reading of "25 % of the highest joint
# torques generated" on the full grids, beside the paper's CPG column, to choose the reading
# (Decision D9 of docs/model.md).
#
# Outputs:  docs/results/robustness/10/readings.json (every reading: the CPG's torques on every
#           configuration of the training grid, exact mode), docs/results/robustness/10_readings/
#           cpg/<grid>_tl<hash>.csv (the CPG under each reading's limits), and
#           docs/results/table10_readings.{json,md} (each reading against the paper, best first).
# Needs:    data/torque.h5 (the decimated readings; `biped-mj datasets build --out data --splits
#           train --no-pid`), docs/results/cpg_mujoco_<grid>_fast.csv (the CPG without a limit in
#           the same physics, for the share it keeps).
# Usage:    eval/table10_readings.sh   (knobs: GRIDS (train,val,test), THREADS (1); resumable:
#           the readings file and complete cells are kept)
# Reduced:  GRIDS=sub8_train,sub8_val,sub8_test eval/table10_readings.sh
# Time here (2 CPU cores, no GPU): the readings 17 min (1240 exact CPG runs, one thread); the
#           CPG under 23 distinct limit sets on the full grids in the fast mode about 50 min.
# Dry run:  DRY_RUN=1 eval/table10_readings.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
grids=${GRIDS:-train,val,test}
threads=${THREADS:-1}
res=docs/results/robustness/10
readings=$res/readings.json
if [ ! -f "$readings" ] || [ "$DRY_RUN" = 1 ]; then
  run mkdir -p "$res"
  run biped-mj torque-limits --grid train --data data/torque.h5 --physics exact \
    --threads "$threads" --readings "$readings" --out "$res/limits.json"
fi
run biped-mj robustness --table 10 --controllers cpg --grids "$grids" --readings "$readings" \
  --physics fast --threads "$threads" --root docs/results/robustness/10_readings \
  --summary out/table10_readings --summary-command "eval/table10_readings.sh"
flat=()
for g in ${grids//,/ }; do flat+=("$g=docs/results/cpg_mujoco_${g}_fast.csv"); done
run biped-mj torque-limits-table --readings "$readings" --root docs/results/robustness/10_readings \
  --flat "${flat[@]}" --out docs/results/table10_readings.md
