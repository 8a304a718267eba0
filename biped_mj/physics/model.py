"""The MuJoCo model of the biped: load ``models/scene.xml`` and write the parameters into it.

``models/taga_biped.xml`` holds the model document's default values; :func:`build_model` rewrites
masses,
inertias, lengths, passive gains and ground gains from a :class:`BodyParams` through
``mujoco.MjSpec``, so a ``--set l2=0.55`` or a mass scale gives a consistent model. Rough
terrain is added as a heightfield that shows the same piecewise-constant yg(x) the contact code
uses (``biped_mj.physics.terrain``); it is visual only (MuJoCo's contact is off).

Actuator layout (``ACT``): 0-5 Tr1..Tr6, then the gated passive and ground actuators.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from biped_mj.errors import BipedError
from biped_mj.files import package_data
from biped_mj.physics.params import DT, BodyParams, Options
from biped_mj.physics.terrain import CELL, N_CELLS, X_START, Terrain

#: actuator indices
ACT = {
    "torque": slice(0, 6),
    "hip_damping": slice(6, 8),
    "knee_stop": slice(8, 10),
    "ground_x": (10, 13),
    "ground_y": (11, 14),
    "ground_damper": (12, 15),
}
NU = 16
#: leg offset along the hinge axis (visual only)
LEG_Y = 0.06
INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _model_dir() -> Path:
    """The MJCF folder: ``models/`` of the checkout, or the installed package's copy of it."""
    return package_data("models")


def build_spec(
    body: BodyParams | None = None,
    options: Options | None = None,
    terrain: Terrain | None = None,
    integrator: str = "RK4",
    dt: float = DT,
    scene: bool = True,
) -> mujoco.MjSpec:
    """An MjSpec of the scene (or the robot alone) with the given parameters written in."""
    body = body or BodyParams()
    options = options or Options()
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"dt must be a positive number, got {dt!r}")
    spec = mujoco.MjSpec.from_file(str(_model_dir() / ("scene.xml" if scene else "taga_biped.xml")))
    spec.option.timestep = dt
    spec.option.integrator = INTEGRATORS[integrator]
    spec.option.gravity = [0.0, 0.0, -body.g]
    l1, l2 = body.l1, body.l2
    spec.body("hip").mass = body.M
    for side, y in (("r", LEG_Y), ("l", -LEG_Y)):
        thigh, shank = spec.body(f"{side}_thigh"), spec.body(f"{side}_shank")
        thigh.pos = [0.0, y, 0.0]
        thigh.mass, thigh.ipos = body.m1, [l1 / 2, 0.0, 0.0]
        thigh.inertia = [1e-6, body.I1, body.I1]
        shank.pos = [l1, 0.0, 0.0]
        shank.mass, shank.ipos = body.m2, [l2 / 2, 0.0, 0.0]
        shank.inertia = [1e-6, body.I2, body.I2]
        spec.geom(f"{side}_thigh").fromto = [0, 0, 0, l1, 0, 0]
        spec.geom(f"{side}_shank").fromto = [0, 0, 0, l2, 0, 0]
        spec.site(f"{side}_foot").pos = [l2, 0.0, 0.0]
        spec.joint(f"{side}_knee").damping = [body.b2, 0.0, 0.0]
        spec.actuator(f"{side}_hip_damping").gainprm[:3] = [0.0, 0.0, -body.b1]
        if options.knee == "spring":
            spec.actuator(f"{side}_knee_stop").gainprm[:3] = [0.0, -body.kk, -body.bk]
        else:  # printed form: the engine writes the whole held torque as ctrl
            spec.actuator(f"{side}_knee_stop").gainprm[:3] = [1.0, 0.0, 0.0]
        spec.actuator(f"{side}_ground_x").gainprm[:3] = [0.0, -body.kg, -body.bg]
        spec.actuator(f"{side}_ground_y").gainprm[:3] = [0.0, -body.kg, 0.0]
        spec.actuator(f"{side}_ground_damper").gainprm[:3] = [0.0, 0.0, -body.bg]
    if not options.ground_moment:
        raise ValueError(
            "ground_moment=False (the C++ reimplementation's bug) exists only in the reference "
            "engine: a MuJoCo foot force always has its moment"
        )
    if scene and terrain is not None and not terrain.flat:
        add_heightfield(spec, terrain)
    return spec


def heightfield_data(
    terrain: Terrain, samples_per_cell: int = 8
) -> tuple[np.ndarray, float, float]:
    """The heightfield of a terrain: (elevation (2, ncol) in [0, 1], lowest z (m), span (m)).

    Cells are sampled ``samples_per_cell`` times; MuJoCo's height is ``lo + span * elevation``.
    """
    cols = np.repeat(terrain.heights(), samples_per_cell)
    lo, hi = float(min(cols.min(), 0.0)), float(max(cols.max(), 0.0))
    span = max(hi - lo, 1e-6)
    return np.tile((cols - lo) / span, (2, 1)), lo, span


def add_heightfield(spec: mujoco.MjSpec, terrain: Terrain, samples_per_cell: int = 8) -> None:
    """Replace the floor plane by a heightfield of the terrain's cells (visual only)."""
    data, lo, span = heightfield_data(terrain, samples_per_cell)
    ncol = data.shape[1]
    length = N_CELLS * CELL
    # sample k sits at X_START + (k + 0.5) * CELL / samples_per_cell, so cells keep their edges
    radius_x = 0.5 * length * (ncol - 1) / ncol
    hf = spec.add_hfield(name="terrain", nrow=2, ncol=ncol, size=[radius_x, 3.0, span, 0.05])
    hf.userdata = data.ravel().tolist()
    floor = spec.geom("floor")
    floor.delete() if hasattr(floor, "delete") else spec.delete(floor)
    spec.worldbody.add_geom(
        name="terrain", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain",
        pos=[X_START + 0.5 * length, 0.0, lo], material="groundplane", contype=0, conaffinity=0,
    )  # fmt: skip


def scale_masses(spec: mujoco.MjSpec, mass_scale: float) -> None:
    """Multiply every body's mass and inertia in ``spec`` by ``mass_scale`` (paper sec. 4.4).

    Compiles to the same masses and inertias as scaling the compiled model's ``body_mass`` and
    ``body_inertia``, as :class:`biped_mj.physics.mujoco_engine.MujocoEngine` does per simulation.
    """
    if not (np.isfinite(mass_scale) and mass_scale > 0):
        raise BipedError(f"mass_scale must be a positive finite number, got {mass_scale!r}")
    if mass_scale == 1.0:
        return
    for b in spec.bodies:
        b.mass = b.mass * mass_scale
        b.inertia = [v * mass_scale for v in b.inertia]


def build_model(
    body: BodyParams | None = None,
    options: Options | None = None,
    terrain: Terrain | None = None,
    integrator: str = "RK4",
    dt: float = DT,
    scene: bool = True,
) -> mujoco.MjModel:
    """Compile the model; see :func:`build_spec`.

    A model that MuJoCo refuses to compile with parameters the user changed (e.g. a zero mass)
    is a :class:`~biped_mj.errors.BipedError` naming them; with the default parameters it is a
    bug and keeps MuJoCo's ValueError.
    """
    spec = build_spec(body, options, terrain, integrator, dt, scene)
    try:
        return spec.compile()
    except ValueError as e:
        import dataclasses

        base = BodyParams()
        changed = {f.name: getattr(body, f.name) for f in dataclasses.fields(BodyParams)
                   if body is not None and getattr(body, f.name) != getattr(base, f.name)}
        if not changed:
            raise
        text = ", ".join(f"{k}={v!r}" for k, v in changed.items())
        raise BipedError(f"the MuJoCo model does not compile with {text}: "
                         f"{' '.join(str(e).split())}") from e
