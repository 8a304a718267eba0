#!/usr/bin/env bash
# Tables 6 and 8 and Fig. 12: the CPG, the torque network, NN + PID and NN + NN on rough terrain
# (roughness multipliers 0 .. 0.04 m), each multiplier on terrain seeds 0, 1, 2 (the same seeds
# for every controller), untrained for it; mean and spread over the seeds, ratio to the CPG.
#
# Outputs:  docs/results/robustness/6_8/<controller>/<grid>_r<m>_s<seed>.csv (one per cell),
#           docs/results/table6_8_rough.{json,md}, docs/figures/fig12_rough.png; with
#           CONFIRM=1 also exact-mode cells under docs/results/robustness_exact/ and the
#           comparison in the same summary.
# Needs:    the project's environment (biped-mj on PATH, or .venv from `make test`) and
#           checkpoints/{torque.pt,position.pt,pid.json,pid_replacement.pt}.
# Usage:    PHYSICS=fast eval/table6_8_rough.sh   (resumable: a complete cell file is skipped;
#           PHYSICS defaults to exact, as in every script, see eval/_lib.sh; FULL_GRIDS (default
#           train,val,test) also runs the paper's full grids on terrain seed 0, beside the sub4
#           grids' terrain seeds; FULL_GRIDS= skips them)
# Reduced:  GRIDS=sub8_val SEEDS=0 eval/table6_8_rough.sh   (the full table's protocol on 1/64 of
#           a grid); the committed tables: GRIDS=sub4_train,sub4_val,sub4_test (the default).
# Time here (2 CPU cores shared by five sessions, no GPU, fast physics, 1 thread, nice 10):
#           measured for the committed table: level 0 on the three sub4 grids ~6 min; each rough
#           level on sub4_train (3 seeds x 80 configs) 4-9 min for the four controllers (CPG
#           12-63 s, torque 77-131 s, NN + PID 92-150 s, NN + NN 82-196 s), ~55 min in all.
#           The three sub4 grids at every level: ~2.5x that; the full grids ~40x.
#           CONFIRM=1 (exact, 3 cells on sub8_train): ~3 min.
# Dry run:  DRY_RUN=1 eval/table6_8_rough.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
grids=${GRIDS:-sub4_train,sub4_val,sub4_test}
seeds=${SEEDS:-0,1,2}
full=${FULL_GRIDS-train,val,test}  # the paper's grids, terrain seed 0 (FULL_GRIDS= skips them)
levels=${LEVELS:-0,0.001,0.002,0.005,0.01,0.015,0.02,0.03,0.04}
controllers=${CONTROLLERS:-cpg,torque,nn+pid,nn+nn}
physics=$PHYSICS  # eval/_lib.sh: exact unless PHYSICS=fast (the committed tables: fast)
threads=${THREADS:-1}
full_note=""
if [ -n "$full" ]; then
  full_note=", and the paper's full grids $full (1240 / 900 / 930 configurations) on terrain seed 0"
fi
grid_note="Grids: $grids (sub4 = every 4th u0 and ramp of the paper's grid: 80 / 64 / 64 configurations) on terrain seeds $seeds$full_note, in $physics physics; the paper's numbers are on its full grids."
if [ "${CONFIRM:-0}" = 1 ]; then
  # exact-mode confirmation on sub8_train (every 8th point: a subset of sub4_train), seed 0:
  # the CPG and the torque network at 0.01 m, the CPG at 0.02 m (three cells)
  exact=(--table 6_8 --grids sub8_train --seeds 0 --physics exact --threads "$threads"
    --root docs/results/robustness_exact --summary docs/results/robustness_exact --figure none)
  run biped-mj robustness "${exact[@]}" --controllers cpg,torque --levels 0.01
  run biped-mj robustness "${exact[@]}" --controllers cpg --levels 0.02
fi
cells=(--table 6_8 --controllers "$controllers" --levels "$levels" "${PHYSICS_ARGS[@]}"
  --threads "$threads" --summary out/table6_8_cells --figure none)
run biped-mj robustness "${cells[@]}" --grids "$grids" --seeds "$seeds"
if [ -n "$full" ]; then
  run biped-mj robustness "${cells[@]}" --grids "$full" --seeds 0
fi
# the table from every cell file, sub4 seeds and full grids together
run biped-mj robustness --table 6_8 --report-only --note "$grid_note" \
  --summary-command "GRIDS=$grids FULL_GRIDS=$full PHYSICS=$physics eval/table6_8_rough.sh" \
  --confirm docs/results/robustness_exact
