#!/usr/bin/env bash
# Table 5's torque networks, why they fall (issue 16), for any set of torque checkpoints: on the
# configurations of sub2_val (45) and sub2_test (39) on which the CPG walks, how many walk 2 s
# (the start-up transient tips the first stride) and 10 s, plus the approximation error of the
# first samples (`eval --mse`: MSE of samples 0..4 and sample 0's share of the loss).
#
# Outputs:  docs/results/startup/<label>_<set>_<seconds>s.csv (provenance in the headers),
#           docs/results/startup/<label>_sub2_val_2s.mse.json and docs/results/startup/table.md
#           (the 10 s runs beside the CPG; a 2 s count is in its CSV).
# Needs:    the checkpoints; docs/results/startup/cpg_walks_sub2_{val,test}.csv (committed) and,
#           for --mse, the data set each checkpoint names (data/torque.h5).
# Usage:    CHECKPOINTS="zero=runs/a/selected.pt learned=runs/b/selected.pt" \
#             eval/startup_transient.sh   (default: torque=checkpoints/torque.pt; PHYSICS,
#           default exact; DURATIONS, default "2 10" (s); an evaluation resumes from its .parts)
# Reduced:  DURATIONS=2 CHECKPOINTS="torque=checkpoints/torque.pt" eval/startup_transient.sh
# Time here (2 cores shared with other jobs, one thread): 1-3 min per checkpoint and set.
# Dry run:  DRY_RUN=1 eval/startup_transient.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
out=docs/results/startup
checkpoints=${CHECKPOINTS:-"torque=checkpoints/torque.pt"}
files=()
for item in $checkpoints; do
  label=${item%%=*}; ckpt=${item#*=}
  mse=1
  for set in sub2_val sub2_test; do
    for s in ${DURATIONS:-2 10}; do
      f="$out/${label}_${set}_${s}s.csv"
      args=(--pipeline torque --checkpoint "$ckpt" --configs "$out/cpg_walks_${set}.csv"
        --seconds "$s" --threads 1 --out "$f")
      if [ "$mse" = 1 ]; then
        mse=0
        args+=(--mse)  # also writes <out>.mse.json
      fi
      run biped-mj eval "${PHYSICS_ARGS[@]}" "${args[@]}"
      # the table sets each beside the CPG's committed 10 s verdicts: only 10 s runs compare
      [ "$s" = 10 ] && files+=("$label, ${s} s=$f")
    done
  done
done
[ ${#files[@]} -gt 0 ] && run biped-mj results --cpg docs/results --files "${files[@]}" --out "$out/table.md"
