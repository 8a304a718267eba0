#!/usr/bin/env bash
# old (7be9ac5, NumPy step) vs new (compiled step) on the same grid, one thread, CPU time
cd /work/main
for g in val; do
  PYTHONPATH=/tmp/old .venv/bin/python /tmp/t3.py /tmp/old_val.npy $g fast 1
  .venv/bin/python /tmp/t3.py /tmp/new_val.npy $g fast 1
done
.venv/bin/python -c "
import numpy as np; a=np.load('/tmp/old_val.npy'); b=np.load('/tmp/new_val.npy'); print('verdicts agree', (a==b).mean(), a.sum(), b.sum())"
