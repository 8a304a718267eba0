#!/usr/bin/env bash
# Section 4.6: Table 11 (share of walking time the COG and the ZMP lie between the feet), Table
# 12 (eigenvalues of the apex return map's Jacobian) and Fig. 15 (the limit cycles), for the
# CPG and the three selected network pipelines (checkpoints/), in the physics mode PHYSICS
# (default exact, the paper's model; eval/_lib.sh).
#
# Outputs:  RESULTS/table11_cog_zmp.{json,md}, RESULTS/table12_stability.{json,md},
#           FIGURES/fig15_limit_cycles.png; per controller OUT/stab_<c>.json and
#           OUT/cog_zmp_<c>.json. Defaults: RESULTS=docs/results, FIGURES=docs/figures,
#           OUT=out/stability.
# Needs:    checkpoints/{torque.pt, position.pt, pid_replacement.pt, pid.json}.
# Usage:    eval/table11_12_stability.sh [RESULTS] [FIGURES] [OUT]
#           U0 (default 4.794871794871795, the train grid's point nearest 6.41 where all four
#           walk on level ground), GRIDS (default sub8_train,sub8_val,sub8_test) and
#           SECTION_LEGS (default "nn_nn=left": the controllers whose apex section is the
#           mirror one, theta2 < pi/2; the shipped NN + NN's hip apexes all come with the left
#           thigh in front at U0, docs/stability.md section 4) from the environment.
# Reduced:  the grids are already sub8 (every 8th u0 and ramp: 52 configurations); GRIDS=
#           sub2_train,sub2_val,sub2_test (785) or train,val,test for the paper's size.
# Time here (2 CPU cores, shared with other jobs, no GPU): 1 to 7 minutes per stability run
#   (CPG 1, networks 5 to 7) and 4 to 12 minutes per controller for the sub8 COG/ZMP shares
#   (measured while writing docs/results/table1{1,2}_*; a full-grid Table 11 would take hours).
# Dry run:  DRY_RUN=1 eval/table11_12_stability.sh   (or --dry-run first): prints the commands.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
res=${1:-docs/results}; fig=${2:-docs/figures}; out=${3:-out/stability}
u0=${U0:-4.794871794871795}
grids=${GRIDS:-sub8_train,sub8_val,sub8_test}
ck=checkpoints
run mkdir -p "$res" "$fig" "$out"
# controller name -> its pipeline options
declare -A opts=(
  [cpg]=""
  [torque]="--checkpoint $ck/torque.pt"
  [nn_pid]="--checkpoint $ck/position.pt --pid-json $ck/pid.json"
  [nn_nn]="--checkpoint $ck/position.pt --replacement $ck/pid_replacement.pt"
)
declare -A name=([cpg]=cpg [torque]=torque [nn_pid]=nn+pid [nn_nn]=nn+nn)
declare -A leg=([cpg]=right [torque]=right [nn_pid]=right [nn_nn]=right)
for kv in ${SECTION_LEGS-nn_nn=left}; do
  k=${kv%%=*}
  if [ -z "${leg[$k]+x}" ] || { [ "${kv#*=}" != right ] && [ "${kv#*=}" != left ]; }; then
    echo "$(basename "$0"): SECTION_LEGS entries are <cpg|torque|nn_pid|nn_nn>=<right|left>, got '$kv'" >&2
    exit 2
  fi
  leg[$k]=${kv#*=}
done
stab=() shares=()
for c in cpg torque nn_pid nn_nn; do
  # shellcheck disable=SC2086  # the options are words
  run biped-mj stability --controller "${name[$c]}" ${opts[$c]} --u0 "$u0" --ramp 0 \
    --max-strides 30 --validate-strides 8 --section-leg "${leg[$c]}" "${PHYSICS_ARGS[@]}" \
    --out "$out/stab_$c.json"
  # shellcheck disable=SC2086
  run biped-mj cog-zmp --controller "${name[$c]}" ${opts[$c]} --grids "$grids" \
    --threads 2 "${PHYSICS_ARGS[@]}" --out "$out/cog_zmp_$c.json"
  stab+=("$out/stab_$c.json")
  shares+=("$out/cog_zmp_$c.json")
done
run biped-mj stability-table --table 12 "${stab[@]}" --out "$res/table12_stability.json" \
  --plot "$fig/fig15_limit_cycles.png" --note "u0 = $u0 on level ground"
run biped-mj stability-table --table 11 "${shares[@]}" --out "$res/table11_cog_zmp.json" \
  --note "grids $grids, $PHYSICS mode"
# the committed Table 11 also passed --no-agreement cpg (its CPG run predates the filter of the
# agreement columns) and a longer --note; the committed Table 12 a longer --note
