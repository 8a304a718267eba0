#!/usr/bin/env bash
# Tables 5 and 8 under Decision D4, the plant's ankle gate: the selected networks with the ankle
# torque of a foot in the air removed (the default) and in the ungated plant (`--option
# ankle_flight=applied`, the engines before D4), on the quarter grids, each beside the CPG on
# the same configurations.
#
# Outputs:  docs/results/ankle_gate/<name>_{removed,applied}.csv (one per pipeline, grid and
#           plant; provenance in the headers) and docs/results/ankle_gate.md (the table).
# Needs:    checkpoints/{torque,position,pid_replacement}.pt, checkpoints/pid.json and the
#           committed CPG verdicts docs/results/cpg_mujoco_{train,val,test}.csv.
# Usage:    eval/ankle_gate.sh   (knobs: GRIDS, default "sub2_train sub2_val sub2_test"; PHYSICS,
#           default fast here; an evaluation resumes from its .parts)
# Reduced:  GRIDS=sub2_val eval/ankle_gate.sh
# Time here (2 cores shared by 4-6 jobs, one thread each, fast mode): the torque network
#   140-300 s per quarter grid and plant, NN + NN 245-360 s; NN + PID is checked on four
#   configurations only (its default PID applies no ankle torque, so D4 cannot change it);
#   the exact-mode confirmation of the torque network 180-200 s per quarter grid.
# Dry run:  DRY_RUN=1 eval/ankle_gate.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
PHYSICS=${PHYSICS:-fast}
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
out=docs/results/ankle_gate
grids=${GRIDS:-"sub2_train sub2_val sub2_test"}
run mkdir -p "$out"
files=()
for g in $grids; do
  for flight in removed applied; do
    run biped-mj eval "${PHYSICS_ARGS[@]}" --pipeline torque --checkpoint checkpoints/torque.pt \
      --grid "$g" --threads 1 --option "ankle_flight=$flight" --out "$out/${g}_${flight}.csv"
    run biped-mj eval "${PHYSICS_ARGS[@]}" --pipeline nn+nn --checkpoint checkpoints/position.pt \
      --replacement checkpoints/pid_replacement.pt --grid "$g" --threads 1 \
      --option "ankle_flight=$flight" --out "$out/nnnn_${g}_${flight}.csv"
    files+=("torque, $flight=$out/${g}_${flight}.csv" "NN + NN, $flight=$out/nnnn_${g}_${flight}.csv")
  done
done
# the torque network under D4 confirmed in the exact mode (CONFIRM=0 skips it)
if [ "${CONFIRM:-1}" != 0 ]; then
  for g in $grids; do
    run biped-mj eval --physics exact --pipeline torque --checkpoint checkpoints/torque.pt \
      --grid "$g" --threads 1 --out "$out/${g}_removed_exact.csv"
    files+=("torque, removed, exact=$out/${g}_removed_exact.csv")
  done
fi
for flight in removed applied; do
  run biped-mj eval "${PHYSICS_ARGS[@]}" --pipeline nn+pid --checkpoint checkpoints/position.pt \
    --pid-json checkpoints/pid.json --configs "$out/nnpid_few_configs.csv" --seconds 3 \
    --threads 1 --option "ankle_flight=$flight" --out "$out/nnpid_few_${flight}.csv"
done
run biped-mj results --cpg docs/results --files "${files[@]}" --out "$out/table.md"
