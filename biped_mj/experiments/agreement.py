"""The scenario both engines run for the agreement check (benchmarks/agreement.py and its test)."""

from __future__ import annotations

import numpy as np

from biped_mj.control.cpg import CPG
from biped_mj.experiments.simulate import ConstantController, simulate
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.params import DT

#: open-loop torques Tr1..Tr6 (N m) of the agreement check
TORQUES = np.array([10.0, -10.0, 5.0, -5.0, 0.0, 0.0])


def trajectory(engine: str, configs: list[RunConfig], seconds: float, dt: float = DT,
               cpg: bool = True, nthread: int = 0) -> np.ndarray:  # fmt: skip
    """q (T, n, 6) every 1 ms (NaN once a simulation has failed), CPG-driven or open loop."""
    kw = {"nthread": nthread} if engine == "mujoco" else {}
    eng = make_engine(engine, configs, dt=dt, **kw)
    if cpg:
        ctrl = CPG(n=len(configs), u0=np.array([c.u0 for c in configs]))
        ctrl.physics_rate = True
    else:
        ctrl = ConstantController(TORQUES)
    res = simulate(eng, ctrl, seconds, record_every=int(round(1e-3 / dt)), stop_failed=False)
    return res.recording.arrays()["q"]
