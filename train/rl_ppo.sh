#!/usr/bin/env bash
# Beyond Table 2's test, the RL baseline (issue 30): PPO (Stable-Baselines3) on the batched
# vector env, two variants, each selected as the imitation networks are (sub2_val, fast mode).
#
#   scratch    the action is the six torques (Box(-1, 1) x (800, 800, 120, 120, 600, 600) N m)
#   residual   the action is added to Taga's CPG torque at every physics step
#
# Both: 64 environments, fast physics, episodes on the (u0, ramp) points of the training grid
# (uniform), the env's reward (forward progress 1.0, alive 0.1, torque cost 0.1), tanh MLP
# 64-64, PPO n_steps 256, batch 4096, 5 epochs, lr 3e-4, seed 0; a checkpoint and a learning-
# curve point (walks on sub4_val) every 500k env-steps (docs/rl.md).
#
# Outputs:  runs/rl/<variant>_s<seed>/ (ckpt_step*.pt, curve.csv, run.json, resume.zip,
#           selection.csv, selected.pt, selected.json, eval/), docs/results/rl/ (the curve,
#           the run record, the selection table and record), checkpoints/rl/<variant>.pt and
#           .json (the selected policies).
# Needs:    the rl extra (`pip install -e '.[rl]'`; `make test` installs it).
# Usage:    train/rl_ppo.sh   (knobs: VARIANTS ("scratch residual"), STEPS (12000000), SEED (0));
#           resumable: a rerun continues each run from its last checkpoint and reuses the
#           selection's evaluations.
# Reduced:  STEPS=1000000 VARIANTS=residual train/rl_ppo.sh
# Time here (2 CPU cores, both variants side by side with two other jobs): about 75 min of
#           one core per variant for 12M env-steps; the selection (24 checkpoints on sub2_val)
#           about 5 min.
# Dry run:  DRY_RUN=1 train/rl_ppo.sh   (or --dry-run first): prints the commands only.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"
variants=${VARIANTS:-scratch residual}
steps=${STEPS:-12000000}
seed=${SEED:-0}
res=docs/results/rl
run mkdir -p "$res" checkpoints/rl
for v in $variants; do
  dir=runs/rl/${v}_s$seed
  run biped-mj train-rl --variant "$v" --steps "$steps" --envs 64 --seed "$seed" --quiet \
    --out "$dir"
  run biped-mj eval --pipeline policy --checkpoint "$dir" --select --grids sub2_val \
    --physics "$SELECT_PHYSICS" --final none
  run cp "$dir/curve.csv" "$res/${v}_curve.csv"
  run cp "$dir/run.json" "$res/${v}_run.json"
  run cp "$dir/selection.csv" "$res/selection_${v}.csv"
  run cp "$dir/selected.json" "$res/selected_${v}.json"
  run cp "$dir/selected.pt" "checkpoints/rl/${v}.pt"
  run cp "$dir/selected.json" "checkpoints/rl/${v}.json"
done
