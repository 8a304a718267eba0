"""``biped-mj view``: watch a controller walk in dm_control's viewer or MuJoCo's own."""

from __future__ import annotations

import argparse
import os

from biped_mj.cli.common import (
    add_config_args,
    add_controller_args,
    add_cpg_preset_arg,
    add_seconds_arg,
    controller_fields,
    cpg_preset_arg,
    pipeline_line,
    run_config,
)
from biped_mj.cli.registry import register


def _view_args(p: argparse.ArgumentParser) -> None:
    add_controller_args(p)
    add_config_args(p)
    p.add_argument("--native", action="store_true",
                   help="MuJoCo's own viewer (mujoco.viewer, the physics loop MuJoCo's, the "
                        "controller a control callback) instead of dm_control's")  # fmt: skip
    add_seconds_arg(p, default=60.0, help="episode length in dm_control's viewer (s)")
    p.add_argument("--camera", default=None,
                   help="camera to open on (default: the one following the robot)")
    add_cpg_preset_arg(p)


def view_setup(args) -> tuple[dict, object, str | None]:
    """The suite task's keyword arguments, the controller factory (None for the CPG, which
    runs inside the physics) and the pipeline line, from the options; nothing opened."""
    from biped_mj.experiments.rollout import RolloutSpec, make_controller

    cfg = run_config(args)
    fields = controller_fields(args)
    cpg = cpg_preset_arg(args.cpg_preset).with_overrides({"u0": cfg.u0})
    spec = RolloutSpec(config=cfg, cpg=cpg, **fields)
    line = pipeline_line(spec)  # loads the networks (and checks them) before any window
    kw: dict = {"u0": cfg.u0, "mass_scale": cfg.mass_scale, "torque_limit": cfg.torque_limit,
                "time_limit": args.seconds, "cpg": spec.controller == "cpg"}  # fmt: skip
    if spec.controller == "cpg":
        kw["cpg_params"] = spec.cpg
    if cfg.roughness > 0:
        kw.update(roughness=cfg.roughness, terrain_seed=cfg.terrain_seed, ramp_deg=cfg.ramp_deg)
    elif cfg.ramp_deg:
        kw["ramp_deg"] = cfg.ramp_deg
    make = None if spec.controller == "cpg" else (lambda: make_controller(spec, n=1))
    return kw, make, line


def _task(kw: dict) -> str:
    return "rough" if "roughness" in kw else ("ramp" if "ramp_deg" in kw else "walk")


@register("view", _view_args)
def cmd_view(args) -> int:
    """Open an interactive viewer (needs a display) on one configuration and controller."""
    import sys

    from biped_mj import cli

    if cli.USER_MUJOCO_GL is None and "dm_control._render" not in sys.modules:
        # a window, not EGL's off-screen buffers: set before dm_control's first import, the
        # suite's (next line), which reads it
        os.environ["MUJOCO_GL"] = "glfw"
    from biped_mj.suite.display import require_display

    require_display()  # the one check of both viewers' entry points, before any network loads
    kw, make, line = view_setup(args)
    if line:
        print(line, flush=True)
    # A viewer's main thread sits in a C render loop, where a Python signal handler never runs:
    # let SIGTERM end the process as usual (a viewer writes no file that could be left half).
    import signal

    from biped_mj import suite

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if args.native:  # on the tracking camera unless --camera names another
        from biped_mj.suite import native

        env = suite.load("taga_biped", _task(kw), task_kwargs=kw)
        native.launch(env.task.config, None if make is None else make(), camera=args.camera)
        return 0
    from biped_mj.suite import viewer

    env_kwargs = None
    if make is not None:  # the env's control step is the controller's period
        env_kwargs = {"control_timestep": make().control_dt}
    env = suite.load("taga_biped", _task(kw), task_kwargs=kw, environment_kwargs=env_kwargs)
    policy = suite.cpg_policy(env) if make is None else viewer.controller_policy(env, make)
    viewer.launch(env, policy, camera=args.camera)
    return 0
