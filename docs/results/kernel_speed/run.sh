#!/usr/bin/env bash
# The former NumPy step (commit 7be9ac5) against the compiled step (this tree) on the same grid,
# one MuJoCo thread, CPU time (time.process_time), back to back: writes the log beside this file.
# Usage: [PY=python] bash docs/results/kernel_speed/run.sh [grid] [mode]   (default: val fast)
set -euo pipefail
cd "$(dirname "$0")/../../.."
g=${1:-val}; mode=${2:-fast}
here=docs/results/kernel_speed
[ -d out/biped_old ] || git worktree add out/biped_old 7be9ac5
PYTHONPATH=out/biped_old ${PY:-.venv/bin/python} $here/t3.py out/old_$g.npy "$g" "$mode" 1
PYTHONPATH=. ${PY:-.venv/bin/python} $here/t3.py out/new_$g.npy "$g" "$mode" 1
${PY:-.venv/bin/python} -c "
import numpy as np; a=np.load('out/old_$g.npy'); b=np.load('out/new_$g.npy')
print('verdicts agree', (a==b).mean(), a.sum(), b.sum())"
