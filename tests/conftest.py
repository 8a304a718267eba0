"""Test-wide settings: off-screen rendering through EGL, whichever test imports MuJoCo first.

``make test`` exports ``MUJOCO_GL=egl``; a bare ``pytest`` would otherwise let dm_control pick
its default GL backend when a suite test runs before a video test, and two backends in one
process abort the renderer.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
