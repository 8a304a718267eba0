#!/usr/bin/env bash
# Remark 2 and Table 13: CMA-ES search of a CPG that walks on more ramps (the `wide` preset),
# then that CPG on the training, validation and test grids.
#
# Outputs:  out/tune/wide.json (the preset with its search history; the search resumes from its
#           saved state), copied over the committed $PRESETS/wide.json (default
#           biped_mj/control/presets, where `--cpg-preset wide` reads it), and
#           out/grids/cpg_wide_<grid>.csv and .png.
# Needs:    only the project's environment (biped-mj on PATH, or .venv from `make test`).
# Usage:    eval/remark2_wide.sh
# Reduced:  GENERATIONS=2 GRIDS=sub2_val eval/remark2_wide.sh   (2 of the 8 generations, one
#           quarter grid; a later full run resumes the search at generation 3. The copy replaces
#           the committed preset: `git checkout biped_mj/control/presets/wide.json` restores it)
# Time here (2 CPU cores, no GPU): about 1 h, recorded: the 8-generation search took 923 s
#   (96-141 s a generation, in the preset's provenance) and the three wide grids 1173 + 702 +
#   585 s (wall_seconds in docs/results/cpg_wide_*.csv). Reduced: 6-8 min (estimate).
# Dry run:  DRY_RUN=1 eval/remark2_wide.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
presets=${PRESETS:-biped_mj/control/presets}
grids=${GRIDS:-"train val test"}
run mkdir -p out/tune out/grids
run biped-mj tune-cpg --out out/tune/wide.json --generations "${GENERATIONS:-8}" --popsize 8 \
  --seconds 5 --u0 3.5,5,6.5,8 --ramps=-7,-4.6667,-2.3333,0,2.3333,4.6667,7 --seed 1
run cp out/tune/wide.json "$presets/wide.json"
for g in $grids; do
  run biped-mj grid "${PHYSICS_ARGS[@]}" --grid "$g" --cpg-preset wide --out "out/grids/cpg_wide_${g}.csv" \
    --map "out/grids/cpg_wide_${g}.png"
done
