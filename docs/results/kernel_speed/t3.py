"""One grid sweep of the CPG, timed by wall and CPU time: t3.py OUT.npy GRID MODE THREADS."""

import sys
import time

import numpy as np

from biped_mj.experiments.grid import SweepSettings, cpg_factory, grid_configs, run_grid
from biped_mj.physics.config import Physics

grid, mode = sys.argv[2], sys.argv[3]
cfgs = grid_configs(grid)
ph = Physics.named(mode)
t0, c0 = time.time(), time.process_time()
sweep = SweepSettings(seconds=10.0, chunk=640, nthread=int(sys.argv[4]))
res = run_grid(cfgs, cpg_factory(), sweep, ph, progress=False)
w, cpu = time.time() - t0, time.process_time() - c0
print(grid, mode, "wall", round(w, 1), "sim_steps", res.sim_steps,
      "k/s", round(res.sim_steps / w / 1e3, 1), "walks", int(res.success.sum()),
      "cpu", round(cpu, 1), "cpu k/s", round(res.sim_steps / cpu / 1e3, 1))  # fmt: skip
np.save(sys.argv[1], res.success)
