"""The PID tracking the patterns' limb angles (paper sec. 3.3-3.4): runs, data and tuning.

:class:`PIDTracker` is a discrete controller for :func:`biped_mj.experiments.simulate.simulate`: at its
control rate it reads each simulation's 100 Hz reference (:class:`biped_mj.control.pid.ReferenceTrack`,
hold or linear) and applies the PID torques of eqs. 16-24 (sign convention of
:mod:`biped_mj.control.pid`). ``build_pid_split`` makes the PID-replacement data set; ``tune-pid``
implements eq. 26: maximise the number of training patterns walked when the PID tracks them.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.cli import COMMANDS, UsageError, _add_model_args, build_model_params

#: PID settings used unless told otherwise: the paper's gains, at the rate and reference reading
#: chosen by measurement (`biped-mj tune-pid`, 40 training patterns x 5 s: the paper's gains walk
#: 22 at 100 Hz hold, 21 at 1 kHz hold, 15 at 1 kHz linear, 12 at 100 Hz linear)
DEFAULT_PID = {"kp": 2000.0, "ki": 400.0, "kd": 150.0, "rate_hz": 100.0, "reference": "hold",
               "sign_convention": "stable", "torque_limit": None}  # fmt: skip


def parse_gains(text: str) -> dict[str, float]:
    """``"KP,KI,KD"`` -> {"kp", "ki", "kd"}; a UsageError names a bad value."""
    try:
        kp, ki, kd = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--pid-gains needs KP,KI,KD, got {text!r}") from None
    if min(kp, ki, kd) < 0 or not all(map(math.isfinite, (kp, ki, kd))):
        raise UsageError(f"--pid-gains must be finite and >= 0, got {text!r}")
    return {"kp": kp, "ki": ki, "kd": kd}


class PIDTracker:
    """Track ``ref`` (n, 1000, 4) limb angles at 100 Hz with the PID at ``rate_hz``."""

    def __init__(self, ref: np.ndarray, body, settings: dict[str, Any]) -> None:
        from biped_mj.control.pid import PID, PIDGains, ReferenceTrack

        rate = float(settings.get("rate_hz", 1000.0))
        if not (math.isfinite(rate) and 0 < rate <= 10000):
            raise ValueError(f"PID rate must be in (0, 10000] Hz, got {rate}")
        self.control_dt = 1.0 / rate
        self.track = ReferenceTrack(np.asarray(ref, dtype=float), 0.01,
                                    settings.get("reference", "linear"))  # fmt: skip
        lim = settings.get("torque_limit")
        self.pid = PID(len(ref), PIDGains(settings["kp"], settings["ki"], settings["kd"]), body,
                       self.control_dt, torque_limit=lim,
                       sign_convention=settings.get("sign_convention", "stable"))  # fmt: skip
        self.last_ref = np.zeros((len(ref), 4))

    def __call__(self, obs) -> np.ndarray:
        ref, ref_dot = self.track.at(obs.t)
        self.last_ref = ref
        return self.pid(ref, ref_dot, obs.theta, obs.omega)

    def reference_at(self, t: float) -> np.ndarray:
        return self.track.at(t)[0]

    def select(self, keep) -> None:
        keep = np.asarray(keep)
        ids = np.flatnonzero(keep) if keep.dtype == bool else keep
        self.track = self.track.select(ids)
        self.pid.select(ids)
        self.last_ref = self.last_ref[ids]


def run_pid(refs, configs, body, options, settings, seconds=10.0, record=False, progress=None):
    """Simulate the PID tracking refs on configs; (result, physics-rate recording or None)."""
    from biped_mj.experiments.simulate import simulate
    from biped_mj.physics.config import make_engine

    eng = make_engine("mujoco", configs, body, options)
    ctrl = PIDTracker(refs, body, settings)
    nsteps = int(round(seconds / 1e-4))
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
    """(inputs (P', 1000, 8), outputs (P', 1000, 6), columns, P') from the PID runs that walk."""
    from tqdm import tqdm

    from biped_mj.learning.decimate import decimate, design
    from biped_mj.physics.config import RunConfig

    cfgs = [RunConfig(**{k: r[k] for k in ("u0", "ramp_deg", "roughness", "terrain_seed",
                                           "mass_scale")}) for r in walked]  # fmt: skip
    nsteps = int(round(seconds / 1e-4))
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
            ys.append(dec[:, :, 8:])
        keep.extend(i + ok)
    bar.close()
    x = np.concatenate(xs) if xs else np.zeros((0, 1000, 8), np.float32)
    y = np.concatenate(ys) if ys else np.zeros((0, 1000, 6), np.float32)
    cols = {k: np.array([float(walked[j][k]) for j in keep]) for k in ("u0", "ramp_deg")}
    return x, y, cols, len(keep)


def pid_success(refs, configs, body, options, settings, seconds=10.0) -> np.ndarray:
    res, _ = run_pid(refs, configs, body, options, settings, seconds)
    return res.success.success


# ----------------------------------------------------------------------------- tune-pid
def _tune_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default="data/position.h5", help="position data set (train split)")
    p.add_argument("--out", "-o", default="pid_tuning.json")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--patterns", type=int, default=None,
                   help="use N evenly spaced training patterns (default: all)")
    p.add_argument("--rates", default="100,1000,10000", help="PID rates to compare (Hz)")
    p.add_argument("--references", default="hold,linear")
    p.add_argument("--evaluations", type=int, default=40, help="CMA-ES evaluations of the gains")
    p.add_argument("--torque-limit", type=float, default=None)
    p.add_argument("--seed", type=int, default=0)
    _add_model_args(p)


def cmd_tune_pid(args) -> int:
    """Eq. 26: PID gains that walk the most training patterns when tracking their angles."""
    from biped_mj.files import atomic_write_text
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.physics.config import RunConfig

    ds = read_dataset(args.data)
    if ds.scenario != "position":
        raise UsageError(f"--data must be the position data set, got scenario {ds.scenario!r}")
    _, refs, cols = ds.physical("train")
    if args.patterns and args.patterns < len(refs):  # an evenly spaced subset of the patterns
        pick = np.unique(np.linspace(0, len(refs) - 1, args.patterns).round().astype(int))
        refs, cols = refs[pick], {k: v[pick] for k, v in cols.items()}
    cfgs = [RunConfig(u0=float(u), ramp_deg=float(r)) for u, r in
            zip(cols["u0"], cols["ramp_deg"], strict=True)]  # fmt: skip
    body, opts, _ = build_model_params(args.set, args.option, args.cpg_preset)
    rates = [float(r) for r in args.rates.split(",")]
    modes = args.references.split(",")
    report: dict[str, Any] = {"patterns": len(cfgs), "torque_limit": args.torque_limit,
                              "seconds": args.seconds, "paper_gains": {}}  # fmt: skip
    best_cfg, best = None, -1
    for rate in rates:
        for mode in modes:
            s = {**DEFAULT_PID, "rate_hz": rate, "reference": mode,
                 "torque_limit": args.torque_limit}  # fmt: skip
            t0 = time.time()
            n_ok = int(pid_success(refs, cfgs, body, opts, s, args.seconds).sum())
            report["paper_gains"][f"{rate:g}Hz_{mode}"] = n_ok
            print(f"paper gains, {rate:g} Hz, {mode}: walks {n_ok}/{len(cfgs)} "
                  f"({time.time() - t0:.0f} s)", flush=True)  # fmt: skip
            if n_ok > best:
                best, best_cfg = n_ok, s
    import cma

    x0 = np.log([best_cfg["kp"], best_cfg["ki"] + 1.0, best_cfg["kd"]])
    es = cma.CMAEvolutionStrategy(x0, 0.5, {"seed": args.seed + 1, "verbose": -9, "popsize": 6,
                                            "maxfevals": args.evaluations})  # fmt: skip
    best_gains, best_n = (best_cfg["kp"], best_cfg["ki"], best_cfg["kd"]), best
    while not es.stop():
        xs = es.ask()
        scores = []
        for x in xs:
            kp, kd = float(np.exp(x[0])), float(np.exp(x[2]))
            ki = max(0.0, float(np.exp(x[1]) - 1.0))
            gains = {**best_cfg, "kp": kp, "ki": ki, "kd": kd}
            n_ok = int(pid_success(refs, cfgs, body, opts, gains, args.seconds).sum())
            scores.append(-n_ok)
            if n_ok > best_n:
                best_n, best_gains = n_ok, (kp, ki, kd)
        es.tell(xs, scores)
        print(f"CMA-ES {es.countevals} evaluations: best {best_n}/{len(cfgs)} with Kp, Ki, Kd = "
              f"{', '.join(f'{g:.1f}' for g in best_gains)}", flush=True)  # fmt: skip
    report["chosen"] = {"rate_hz": best_cfg["rate_hz"], "reference": best_cfg["reference"]}
    report["tuned"] = {"kp": best_gains[0], "ki": best_gains[1], "kd": best_gains[2],
                       "walks": best_n}  # fmt: skip
    atomic_write_text(Path(args.out), json.dumps(report, indent=1))
    print(json.dumps(report))
    return 0


COMMANDS["tune-pid"] = (_tune_args, cmd_tune_pid)
