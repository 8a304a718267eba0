"""The PID tracking the patterns' limb angles (paper sec. 3.3-3.4): runs, data and tuning.

:class:`PIDTracker` is a discrete controller for :func:`biped_mj.experiments.simulate.simulate`: at
its
control rate it reads each simulation's 100 Hz reference
(:class:`biped_mj.control.pid.ReferenceTrack`,
hold or linear) and applies the PID torques of eqs. 16-24 (sign convention of
:mod:`biped_mj.control.pid`). ``build_pid_split`` makes the PID-replacement data set; ``tune-pid``
implements eq. 26: maximise the number of training patterns walked when the PID tracks them.
"""

from __future__ import annotations

import numpy as np

from biped_mj.control.pid import DEFAULT_PID, PIDTracker, parse_gains  # noqa: F401 (re-exported)
from biped_mj.errors import BipedError
from biped_mj.physics.config import PhysicsMode
from biped_mj.physics.params import DT


def run_pid(refs, configs, body, options, settings, seconds=10.0, record=False, progress=None,
            physics: PhysicsMode | None = None):  # fmt: skip
    """Simulate the PID tracking refs on configs; (result, physics-rate recording or None).

    A recording (for the data sets) is made in the exact mode only."""
    from biped_mj.experiments.simulate import simulate
    from biped_mj.physics.config import make_engine

    physics = physics or PhysicsMode()
    if record and not physics.is_exact:
        raise BipedError("PID data are recorded in the exact mode (the decimation filter is "
                         "designed for 10 kHz)")  # fmt: skip
    eng = make_engine("mujoco", configs, body, options, physics.dt,
                      integrator=physics.integrator)  # fmt: skip
    ctrl = PIDTracker(refs, body, settings)
    nsteps = int(round(seconds / physics.dt))
    buf = np.zeros((len(configs), nsteps, 14), np.float32) if record else None

    def observer(step, obs, torque, engine):
        if step >= nsteps:
            return
        rows = np.empty((len(engine.ids), 14), np.float32)
        rows[:, :4] = ctrl.reference_at(obs.t)
        rows[:, 4:8] = obs.theta
        rows[:, 8:14] = torque
        buf[engine.ids, step] = rows

    res = simulate(eng, ctrl, seconds, progress=progress, count_sim_steps=True,
                   observer=observer if record else None)  # fmt: skip
    return res, buf


def build_pid_split(refs, walked, body, options, settings, seconds, progress=True, desc="PID",
                    chunk: int = 64):  # fmt: skip
    """(inputs (P', 1000, 8), outputs (P', 1000, 6), columns, P') from the PID runs that walk.

    Under the settings' ``torque_limit`` the decimated outputs are clipped to it as the PID's
    are (the filter's ripple overshoots a saturated torque)."""
    from tqdm import tqdm

    from biped_mj.learning.decimate import decimate, design
    from biped_mj.physics.config import RunConfig

    cfgs = [RunConfig(**{k: r[k] for k in ("u0", "ramp_deg", "roughness", "terrain_seed",
                                           "mass_scale")}) for r in walked]  # fmt: skip
    nsteps = int(round(seconds / DT))
    xs, ys, keep = [], [], []
    bar = tqdm(total=len(cfgs) * nsteps, desc=desc, unit="sim-step", unit_scale=True,
               disable=not progress)  # fmt: skip
    for i in range(0, len(cfgs), chunk):
        res, buf = run_pid(refs[i : i + chunk], cfgs[i : i + chunk], body, options, settings,
                           seconds, record=True, progress=bar.update)  # fmt: skip
        ok = np.flatnonzero(res.success.success)
        if len(ok):
            dec = decimate(buf[ok], design(), axis=1).astype(np.float32)
            xs.append(dec[:, :, :8])
            y = dec[:, :, 8:]
            lim = settings.get("torque_limit")
            if lim is not None:
                lim = np.asarray(lim, dtype=np.float32)
                y = np.clip(y, -lim, lim)
            ys.append(y)
        keep.extend(i + ok)
    bar.close()
    x = np.concatenate(xs) if xs else np.zeros((0, 1000, 8), np.float32)
    y = np.concatenate(ys) if ys else np.zeros((0, 1000, 6), np.float32)
    cols = {k: np.array([float(walked[j][k]) for j in keep]) for k in ("u0", "ramp_deg")}
    return x, y, cols, len(keep)


def pid_success(refs, configs, body, options, settings, seconds=10.0,
                physics: PhysicsMode | None = None) -> np.ndarray:  # fmt: skip
    """Which simulations walk with the PID tracking ``refs`` (n,) bool."""
    res, _ = run_pid(refs, configs, body, options, settings, seconds, physics=physics)
    return res.success.success
