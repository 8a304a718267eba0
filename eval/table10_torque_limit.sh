#!/usr/bin/env bash
# Table 10: the controllers under the torque limit of Decision D9 (docs/model.md: the reading
# of "25 % of the highest joint torques generated", `biped-mj torque-limits`): the CPG,
# the unchanged networks (torque.pt, NN + PID, NN + NN), and, when train/table10_torque_limit.sh
# has made them, the networks retrained / the PID re-tuned under the limit.
#
# Outputs:  docs/results/robustness/10/limits.json (the six limits and the reading),
#           docs/results/robustness/10/<controller>/<grid>_tl<hash>.csv (one per cell),
#           docs/results/table10_torque_limit.{json,md}; with CONFIRM=1 exact-mode cells under
#           docs/results/robustness_exact/ and the comparison in the same summary.
# Needs:    the project's environment (biped-mj on PATH, or .venv from `make test`),
#           checkpoints/*.pt and docs/results/robustness/10/readings.json (every reading of the
#           limit, eval/table10_readings.sh; else it is made: 17 min); optionally the
#           retrained columns of train/table10_torque_limit.sh (its COLUMNS torque, nn+pid and
#           nn+nn), each an extra column when there: the shipped copies for D9's limit
#           checkpoints/torque_limit_d9_l2-<L2>.pt, checkpoints/pid_limit_d9.json (a tune-pid
#           report: the gains searched under the limit, and the limit) and
#           checkpoints/pid_replacement_limit_d9.pt, else the runs' runs/torque_limit_l2-*_m199/
#           selected.pt, runs/pid_limit/pid.json and runs/pid_replacement_limit_m199/selected.pt.
#           (checkpoints/torque_limit_l2-<L2>.pt, pid_limit.json and pid_replacement_limit.pt
#           are the former limits' networks and gains, behind the table's sub4 rows.)
# Usage:    PHYSICS=fast eval/table10_torque_limit.sh   (resumable: the limits and complete cells are kept)
# Reduced:  GRIDS=sub8_val eval/table10_torque_limit.sh; the committed table:
#           GRIDS=sub4_train,sub4_val,sub4_test (the default).
# Time here (2 CPU cores shared, no GPU): the limits from the readings file at once; each
#           controller on the sub4 grids (208 configs, fast physics) 1-4 min.
# Dry run:  DRY_RUN=1 eval/table10_torque_limit.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
grids=${GRIDS:-sub4_train,sub4_val,sub4_test}
physics=$PHYSICS  # eval/_lib.sh: exact unless PHYSICS=fast (the committed tables: fast)
threads=${THREADS:-1}
grid_note="Grids: $grids (sub4 = every 4th u0 and ramp of the paper's grid: 80 / 64 / 64 configurations) in $physics physics; the paper's numbers are on its full grids (1240 / 900 / 930)."
limits=docs/results/robustness/10/limits.json
readings=docs/results/robustness/10/readings.json
if [ ! -f "$limits" ] || [ "$DRY_RUN" = 1 ]; then  # Decision D9's reading (docs/model.md)
  run mkdir -p docs/results/robustness/10
  if [ -f "$readings" ]; then
    run biped-mj torque-limits --from-readings "$readings" --out "$limits"
  else
    run biped-mj torque-limits --grid train --data data/torque.h5 --physics exact \
      --threads "$threads" --readings "$readings" --out "$limits"
  fi
fi
controllers=cpg,torque,nn+pid,nn+nn
extra=()
shipped() {  # shipped() FILE RUN_FILE: the shipped copy under checkpoints/, else the run's
  if [ -f "$1" ]; then echo "$1"; elif [ -f "$2" ]; then echo "$2"; fi
}
for l2 in 0 0.005 0.05 0.5; do  # the torque networks retrained on clipped targets
  ck=$(shipped checkpoints/torque_limit_d9_l2-${l2}.pt runs/torque_limit_l2-${l2}_m199/selected.pt)
  if [ -n "$ck" ]; then extra+=(--controller "torque_l2-${l2}=torque:$ck"); controllers+=",torque_l2-${l2}"; fi
done
# NN + PID with the gains the paper's search under the limit found (4500, 0, 600), not searched
extra+=(--controller "nn+pid_paper_gains=nn+pid:checkpoints/position.pt:docs/results/robustness/10/pid_paper_gains.json")
controllers+=",nn+pid_paper_gains"
notes=()
pid_limit=$(shipped checkpoints/pid_limit_d9.json runs/pid_limit/pid.json)
if [ -n "$pid_limit" ]; then  # NN + PID with the PID gains searched under the limit
  extra+=(--controller "nn+pid_limit=nn+pid:checkpoints/position.pt:$pid_limit")
  controllers+=",nn+pid_limit"
  notes+=(--note "nn+pid_limit: position.pt with the PID gains eq. 26 searched under the limit ($pid_limit, the tune-pid --limits report of train/table10_torque_limit.sh).")
fi
rep_limit=$(shipped checkpoints/pid_replacement_limit_d9.pt runs/pid_replacement_limit_m199/selected.pt)
if [ -n "$rep_limit" ]; then  # the replacement retrained under it
  extra+=(--controller "nn+nn_limit=nn+nn:checkpoints/position.pt:$rep_limit")
  controllers+=",nn+nn_limit"
  notes+=(--note "nn+nn_limit: position.pt with the PID replacement retrained on PID data recorded under the limit (data/pid_limit.h5) and selected by validation success under it (train/table10_torque_limit.sh).")
fi
if [ "${CONFIRM:-0}" = 1 ]; then
  # exact-mode confirmation on sub8_train (a subset of sub4_train): the CPG, the torque network
  # and NN + PID under the limit (three cells)
  run biped-mj robustness --table 10 --limits "$limits" --controllers cpg,torque,nn+pid \
    --grids sub8_train --physics exact --threads "$threads" \
    --root docs/results/robustness_exact --summary docs/results/robustness_exact
fi
run biped-mj robustness --table 10 --limits "$limits" --controllers "$controllers" "${extra[@]}" \
  --grids "$grids" "${PHYSICS_ARGS[@]}" --threads "$threads" \
  --note "$grid_note" --summary-command "GRIDS=$grids PHYSICS=$physics eval/table10_torque_limit.sh" \
  --note "torque, nn+pid and nn+nn are the UNCHANGED selected networks and PID (not retrained or re-tuned for the limit); the paper's retrained columns are torque_l2-*, nn+pid_limit and nn+nn_limit." \
  --note "nn+pid_paper_gains: position.pt with the PID gains the paper's eq. 26 search found under the limit (Kp, Ki, Kd = 4500, 0, 600; rate, reference and sign of checkpoints/pid.json), taken from the paper, not searched here." \
  ${notes[@]+"${notes[@]}"} --confirm docs/results/robustness_exact
