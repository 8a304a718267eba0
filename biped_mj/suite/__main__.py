"""Open a taga_biped task in dm_control's interactive viewer (needs a display).

It opens running, on the camera that follows the robot, and prints the keys that matter.
``biped-mj view`` does the same for any controller (the trained pipelines too), and
``biped-mj view --native`` opens MuJoCo's own viewer instead.

.venv/bin/python -m biped_mj.suite walk --cpg --u0 4
.venv/bin/python -m biped_mj.suite ramp --cpg --ramp-deg 5
.venv/bin/python -m biped_mj.suite rough --cpg --roughness 0.01
"""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    """Parse, check the display, open the viewer; a bad value or no display: one line on
    stderr and exit status 2 (as ``biped-mj view``)."""
    ap = argparse.ArgumentParser(
        prog="python -m biped_mj.suite",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("task", choices=["walk", "ramp", "rough"])
    ap.add_argument("--cpg", action="store_true", help="run the CPG inside the physics")
    ap.add_argument("--u0", type=float, default=None)
    ap.add_argument("--ramp-deg", type=float, default=None)
    ap.add_argument("--roughness", type=float, default=None)
    ap.add_argument("--camera", default=None, help="camera to open on (default: the tracking one)")
    args = ap.parse_args(argv)

    from biped_mj.errors import BipedError
    from biped_mj.suite import cpg_policy, load
    from biped_mj.suite.display import require_display
    from biped_mj.suite.viewer import launch

    kwargs = {"cpg": args.cpg}
    if args.u0 is not None:
        kwargs["u0"] = args.u0
    if args.ramp_deg is not None:
        kwargs["ramp_deg"] = args.ramp_deg
    if args.roughness is not None:
        kwargs["roughness"] = args.roughness
    try:
        require_display()
        env = load("taga_biped", args.task, task_kwargs=kwargs)
        launch(env, policy=cpg_policy(env), camera=args.camera)
    except BipedError as e:
        print(f"{ap.prog}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
