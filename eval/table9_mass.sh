#!/usr/bin/env bash
# Table 9: the CPG, the torque network, NN + PID and NN + NN with every mass and inertia scaled
# by 1.0 .. 1.3; nothing retrained or retuned; ratio of each network to the CPG.
#
# Outputs:  docs/results/robustness/9/<controller>/<grid>_m<scale>.csv (one per cell),
#           docs/results/table9_mass.{json,md}; with CONFIRM=1 also exact-mode cells under
#           docs/results/robustness_exact/ and the comparison in the same summary.
# Needs:    the project's environment (biped-mj on PATH, or .venv from `make test`) and
#           checkpoints/{torque.pt,position.pt,pid.json,pid_replacement.pt}.
# Usage:    PHYSICS=fast eval/table9_mass.sh            (resumable: a complete cell file is skipped)
# Reduced:  GRIDS=sub8_val MASS_SCALES=1.0,1.3 eval/table9_mass.sh; the committed table:
#           GRIDS=sub4_train,sub4_val,sub4_test (the default).
# Time here (2 CPU cores shared, no GPU, fast physics, 1 thread, nice 10): measured for the
#           committed table (sub8_train, 20 configs): ~8 min for the 7 scales and four
#           controllers; sub4_train ~4x that, the full grids ~60x. CONFIRM=1: ~3 min.
# Dry run:  DRY_RUN=1 eval/table9_mass.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
grids=${GRIDS:-sub4_train,sub4_val,sub4_test}
full=${FULL_GRIDS-train,val,test}  # the paper's grids (FULL_GRIDS= skips them)
levels=${MASS_SCALES:-1.0,1.05,1.1,1.15,1.2,1.25,1.3}
controllers=${CONTROLLERS:-cpg,torque,nn+pid,nn+nn}
physics=$PHYSICS  # eval/_lib.sh: exact unless PHYSICS=fast (the committed tables: fast)
threads=${THREADS:-1}
full_note=""
if [ -n "$full" ]; then
  full_note=" and the paper's full grids $full (1240 / 900 / 930 configurations)"
fi
grid_note="Grids: $grids (sub4 = every 4th u0 and ramp of the paper's grid: 80 / 64 / 64 configurations)$full_note in $physics physics; the paper's numbers are on its full grids."
if [ "${CONFIRM:-0}" = 1 ]; then
  # exact-mode confirmation on sub8_train (every 8th point: a subset of sub4_train): the CPG
  # and the torque network at x1.2, the CPG at x1.3 (three cells)
  exact=(--table 9 --grids sub8_train --physics exact --threads "$threads"
    --root docs/results/robustness_exact --summary docs/results/robustness_exact)
  run biped-mj robustness "${exact[@]}" --controllers cpg,torque --levels 1.2
  run biped-mj robustness "${exact[@]}" --controllers cpg --levels 1.3
fi
cells=(--table 9 --controllers "$controllers" --levels "$levels" "${PHYSICS_ARGS[@]}"
  --threads "$threads" --summary out/table9_cells)
run biped-mj robustness "${cells[@]}" --grids "$grids"
if [ -n "$full" ]; then
  run biped-mj robustness "${cells[@]}" --grids "$full"
fi
run biped-mj robustness --table 9 --report-only --note "$grid_note" \
  --summary-command "GRIDS=$grids FULL_GRIDS=$full PHYSICS=$physics eval/table9_mass.sh" \
  --note "The paper's Table 9 levels and numbers are not legible in its text; its claims (Sec. 4.4) are compared in the report." \
  --confirm docs/results/robustness_exact
