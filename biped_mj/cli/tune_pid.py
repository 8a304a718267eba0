"""``biped-mj tune-pid``: eq. 26, PID gains that walk the most training patterns.

With ``--torque-limit`` (one value or six, Tr1..Tr6) or ``--limits FILE`` the PID's output is
clipped per joint during the whole search (Table 10's search under the limit); the report's
``torque_limit`` records it, so ``--pid-json REPORT`` (eval, rollout, datasets build,
robustness) applies the same clip."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.cli.common import (
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_seconds_arg,
    build_model_params,
    limit_option,
    physics_from_args,
    torque_limit_arg,
)
from biped_mj.cli.registry import register
from biped_mj.control.pid import DEFAULT_PID
from biped_mj.errors import UsageError
from biped_mj.experiments.pid_data import pid_success
from biped_mj.files import provenance


def _tune_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default="data/position.h5", help="position data set (train split)")
    add_out_arg(p, "the report JSON", default="pid_tuning.json")
    add_seconds_arg(p, help="simulated time per pattern (s)")
    p.add_argument("--patterns", type=int, default=None,
                   help="use N evenly spaced training patterns (default: all)")
    p.add_argument("--rates", default="100,1000,10000", help="PID rates to compare (Hz)")
    p.add_argument("--references", default="hold,linear")
    p.add_argument("--evaluations", type=int, default=40, help="CMA-ES evaluations of the gains")
    p.add_argument("--torque-limit", type=torque_limit_arg, default=None,
                   help="search under this PID output clip (N m): one number for every joint "
                        "or six, Tr1..Tr6 (Table 10); recorded in the report")  # fmt: skip
    p.add_argument("--limits", default=None,
                   help="the torque limit from a limits JSON of `biped-mj torque-limits` (its "
                        "six 'limits'), instead of --torque-limit")  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    add_physics_args(p)
    add_model_args(p)


def cmd_tune_pid(args) -> int:
    """Eq. 26: PID gains that walk the most training patterns when tracking their angles."""
    from biped_mj.files import atomic_write_text, check_writable
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.physics.config import RunConfig

    check_writable(args.out, "--out")  # before any simulation
    limit = limit_option(args.torque_limit, args.limits, "--torque-limit")
    ds = read_dataset(args.data)
    if ds.scenario != "position":
        raise UsageError(f"--data must be the position data set, got scenario {ds.scenario!r}")
    _, refs, cols = ds.physical("train")
    if args.patterns and args.patterns < len(refs):  # an evenly spaced subset of the patterns
        pick = np.unique(np.linspace(0, len(refs) - 1, args.patterns).round().astype(int))
        refs, cols = refs[pick], {k: v[pick] for k, v in cols.items()}
    cfgs = [RunConfig(u0=float(u), ramp_deg=float(r)) for u, r in
            zip(cols["u0"], cols["ramp_deg"], strict=True)]  # fmt: skip
    physics = physics_from_args(args)
    body, opts, _ = build_model_params(args.set, args.option, args.cpg_preset)
    rates = [float(r) for r in args.rates.split(",")]
    modes = args.references.split(",")
    report: dict[str, Any] = {"provenance": provenance(), "physics": physics.to_dict(),
                              "patterns": len(cfgs),
                              "torque_limit": limit, "seconds": args.seconds,
                              "paper_gains": {}}  # fmt: skip
    if args.limits:
        report["torque_limit_source"] = str(args.limits)
    best_cfg, best = None, -1
    for rate in rates:
        for mode in modes:
            s = {**DEFAULT_PID, "rate_hz": rate, "reference": mode,
                 "torque_limit": limit}  # fmt: skip
            t0 = time.time()
            n_ok = int(pid_success(refs, cfgs, body, opts, s, args.seconds, physics).sum())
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
            n_ok = int(pid_success(refs, cfgs, body, opts, gains, args.seconds, physics).sum())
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
    print(f"wrote {args.out}")
    return 0


register("tune-pid", _tune_args)(cmd_tune_pid)
