"""The suite's physics step rate (one simulation), against MuJoCo's raw step on the same model.

    python benchmarks/suite_step.py [--seconds 0.5] [--repeats 3] [--out DIR]

For each physics mode (exact: RK4 at 1e-4 s; fast: implicitfast at 5e-4 s, set on the suite
model's ``opt`` so that the same script runs on any version of the suite) it measures, in the
same run and on the same model:

* ``raw``: ``mujoco.mj_step(m, d, nstep)``, MuJoCo's own loop in C over the suite's MjData, no
  gates, no controller (the baseline), with MuJoCo's stage timers as the Python bindings leave
  them (``raw``, the baseline of ``ratio``) and off (``raw, timers off``: how the engine's
  compiled loop steps, :func:`biped_mj.physics.fused_step.stage_timers_off`);
* ``held``: the suite's ``Physics.step(n)`` with a held action (constant torques), one call
  per control step (n = 0.01 s / dt, as ``control.Environment.step`` calls it);
* ``cpg``: the same with ``cpg=True`` (the CPG integrated inside the physics at every step);
* ``env cpg``: ``env.step`` of a ``cpg=True`` env (dm_control's Environment: the physics
  step above, then the task's observation, reward and termination), per physics step;
* ``native cpg``: MuJoCo's own loop as its viewer runs it, ``mujoco.mj_step`` from Python once
  per physics step, with :class:`biped_mj.suite.native.NativeControl` (``mjcb_control``)
  preparing each step (the CPG inside).

Rates are physics steps per second, by wall time and by this process's CPU time (``cpu``: the
measure that other jobs on the cores distort least), each the best of ``--repeats`` stretches
of ``--seconds`` (the episode restarted between stretches, outside the clock, and every 1 s of
simulated time, so that a held action's fall does not leave the biped lying); ``ratio`` = rate
/ raw rate (CPU time). Prints a Markdown table; with ``--out``, writes ``suite_step.json`` /
``suite_step.md`` there with the machine, its load and provenance.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import mujoco
import numpy as np

from biped_mj import suite
from biped_mj.files import atomic_write_text, provenance
from biped_mj.physics.fused_step import stage_timers_off
from biped_mj.suite import native

#: (integrator, physics step in s) of the physics modes (biped_mj.physics.config.PHYSICS_MODES)
MODES = {"exact": (mujoco.mjtIntegrator.mjINT_RK4, 1e-4),
         "fast": (mujoco.mjtIntegrator.mjINT_IMPLICITFAST, 5e-4)}  # fmt: skip
CONTROL_DT = 0.01  # s: the suite's control step
#: open-loop torques Tr1..Tr6 (N m), as biped_mj.experiments.agreement's
TORQUES = np.array([10.0, -10.0, 5.0, -5.0, 0.0, 0.0])
RESTART = 1.0  # s of simulated time between episode restarts


def make_env(mode: str, cpg: bool):
    """A walk env of the mode: the model's integrator and step set after it was built, and
    the env's substeps per control step given (it would count them with the exact step)."""
    integrator, dt = MODES[mode]
    env = suite.load("taga_biped", "walk",
                     task_kwargs={"cpg": cpg, "u0": 4.5, "torque_limit": math.inf,
                                  "time_limit": math.inf},
                     environment_kwargs={"control_timestep": None,
                                         "n_sub_steps": int(round(CONTROL_DT / dt))})  # fmt: skip
    opt = env.physics.model.opt
    opt.integrator, opt.timestep = integrator, dt
    return env


def timed(run, restart, seconds: float, repeats: int) -> tuple[float, float]:
    """Best (wall, CPU) physics steps per second of ``run()`` (returns the steps it took),
    called until ``seconds`` of wall time have passed, ``repeats`` times; ``restart()``
    (untimed) before each stretch and whenever run() returns None (a restart is due)."""
    best_wall = best_cpu = 0.0
    for _ in range(repeats):
        restart()
        steps, wall, cpu = 0, 0.0, 0.0
        while wall < seconds:
            w0, c0 = time.perf_counter(), time.process_time()
            k = run()
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
            if k is None:
                restart()
            else:
                steps += k
        best_wall = max(best_wall, steps / wall)
        best_cpu = max(best_cpu, steps / max(cpu, 1e-9))
    return best_wall, best_cpu


def measure(mode: str, seconds: float, repeats: int) -> dict[str, tuple[float, float]]:
    out = {}
    dt = MODES[mode][1]
    nsub = int(round(CONTROL_DT / dt))
    per_restart = int(round(RESTART / CONTROL_DT))

    # raw: MuJoCo's loop in C on the suite's own model and data
    env = make_env(mode, cpg=False)
    physics = env.physics
    m, d = physics.model.ptr, physics.data.ptr

    def raw_restart():
        env.task.initialize_episode(physics)
        raw_restart.calls = 0

    def raw_run():
        raw_restart.calls += 1
        if raw_restart.calls > per_restart:
            return None
        mujoco.mj_step(m, d, nstep=nsub)
        return nsub

    out["raw"] = timed(raw_run, raw_restart, seconds, repeats)
    with stage_timers_off():
        out["raw, timers off"] = timed(raw_run, raw_restart, seconds, repeats)

    # the suite's Physics.step, one call per control step
    for name, cpg in (("held", False), ("cpg", True)):
        env = make_env(mode, cpg=cpg)
        physics = env.physics
        action = np.zeros(6) if cpg else TORQUES

        def restart(env=env, physics=physics, action=action):
            env.task.initialize_episode(physics)
            physics.set_control(action)
            restart.calls = 0

        def run(physics=physics, restart=restart):
            restart.calls += 1
            if restart.calls > per_restart:
                return None
            physics.step(nsub)
            return nsub

        out[name] = timed(run, restart, seconds, repeats)

    # dm_control's Environment.step with the CPG inside: physics + observation + reward
    env = make_env(mode, cpg=True)
    zero = np.zeros(6)

    def env_restart(env=env):
        env.reset()
        env_restart.calls = 0

    def env_run(env=env):
        env_restart.calls += 1
        if env_restart.calls > per_restart:
            return None
        env.step(zero)
        return nsub

    out["env cpg"] = timed(env_run, env_restart, seconds, repeats)

    # MuJoCo's own loop (its viewer's), the step prepared by the control callback
    env = make_env(mode, cpg=True)
    physics = env.physics
    m, d = physics.model.ptr, physics.data.ptr

    def native_restart(env=env, physics=physics):
        env.task.initialize_episode(physics)
        native_restart.calls = 0

    def native_run(m=m, d=d):
        native_restart.calls += 1
        if native_restart.calls > per_restart:
            return None
        for _ in range(nsub):
            mujoco.mj_step(m, d)
        return nsub

    with native.NativeControl(physics):
        out["native cpg"] = timed(native_run, native_restart, seconds, repeats)
    return out


def table(results: dict[str, dict[str, tuple[float, float]]]) -> str:
    lines = ["| mode | path | steps/s (wall) | steps/s (CPU) | us/step (CPU) | ratio to raw (CPU) "
             "| ratio to raw, timers off (CPU) |",
             "|---|---|---:|---:|---:|---:|---:|"]  # fmt: skip
    for mode, rows in results.items():
        raw, raw_off = rows["raw"][1], rows["raw, timers off"][1]
        for name, (wall, cpu) in rows.items():
            lines.append(f"| {mode} | {name} | {wall:,.0f} | {cpu:,.0f} | {1e6 / cpu:.2f} "
                         f"| {cpu / raw:.3f} | {cpu / raw_off:.3f} |")  # fmt: skip
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=0.5, help="wall seconds per stretch")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--modes", default="exact,fast")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    # warm-up: compile and load whatever the step needs before anything is timed
    for mode in args.modes.split(","):
        measure(mode, 0.02, 1)
    results = {mode: measure(mode, args.seconds, args.repeats) for mode in args.modes.split(",")}
    text = table(results)
    load = os.getloadavg()
    head = (f"suite step rate, one simulation; load average {load[0]:.2f} {load[1]:.2f} "
            f"{load[2]:.2f} on {os.cpu_count()} cores")  # fmt: skip
    print(head)
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        doc = {"provenance": provenance(), "load": load, "cpus": os.cpu_count(),
               "results": {m: {k: {"wall": w, "cpu": c} for k, (w, c) in r.items()}
                           for m, r in results.items()}}  # fmt: skip
        atomic_write_text(args.out / "suite_step.json", json.dumps(doc, indent=1) + "\n")
        atomic_write_text(args.out / "suite_step.md", f"{head}\n\n{text}\n")


if __name__ == "__main__":
    main()
