#!/usr/bin/env bash
# The RL baseline under Table 2's test and Tables 6/8 and 9's conditions (issue 30): each
# selected policy (checkpoints/rl/<variant>.pt, train/rl_ppo.sh) on the paper's three full
# grids in the fast mode, confirmed in the exact mode on the sub4 grids, on rough ground
# (0.01 and 0.02 m, terrain seed 0, full grids, as Tables 6/8's full-grid cells) and at mass
# x1.2 (sub4 grids, as Table 9's cells); then the summary beside the CPG and the imitation
# networks.
#
# Outputs:  docs/results/rl/<variant>_<grid>_fast.csv, <variant>_sub4_<grid>_exact.csv,
#           <variant>_<grid>_r<level>_fast.csv, <variant>_sub4_<grid>_m1.2_fast.csv,
#           imitation_cost.json; docs/results/rl.{md,json}; docs/figures/rl_curve.png.
# Needs:    checkpoints/rl/<variant>.pt (train/rl_ppo.sh), the rl extra, and for the
#           comparison docs/results/cpg_mujoco_<grid>_fast.csv and the imitation networks'
#           full-grid files and robustness cells (committed).
# Usage:    eval/rl_ppo.sh   (knobs: VARIANTS ("scratch residual"); a complete result file of
#           the same job is reused)
# Reduced:  VARIANTS=residual GRIDS=sub8_val eval/rl_ppo.sh   (GRIDS: the fast-mode grids)
# Time here (2 CPU cores, one thread): per variant the three full grids ~3 min, the exact
#           confirmation ~3 min, rough ground ~8 min, mass ~1 min.
# Dry run:  DRY_RUN=1 eval/rl_ppo.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"
variants=${VARIANTS:-scratch residual}
grids=${GRIDS:-train val test}
res=docs/results/rl
run mkdir -p "$res" docs/figures
for v in $variants; do
  pol=(--pipeline policy --checkpoint "checkpoints/rl/$v.pt")
  for g in $grids; do
    run biped-mj eval "${pol[@]}" --grid "$g" --physics fast --out "$res/${v}_${g}_fast.csv"
  done
  for g in train val test; do
    run biped-mj eval "${pol[@]}" --grid "sub4_$g" --physics exact \
      --out "$res/${v}_sub4_${g}_exact.csv"
    run biped-mj eval "${pol[@]}" --grid "sub4_$g" --physics fast --mass-scale 1.2 \
      --out "$res/${v}_sub4_${g}_m1.2_fast.csv"
    for r in 0.01 0.02; do
      run biped-mj eval "${pol[@]}" --grid "$g" --physics fast --roughness "$r" \
        --terrain-seed 0 --out "$res/${v}_${g}_r${r}_fast.csv"
    done
  done
done
run biped-mj rl-summary --results docs/results --out docs/results/rl.md \
  --figure docs/figures/rl_curve.png
