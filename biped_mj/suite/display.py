"""Windows, and dm_control imported without GLFW's noise.

Importing dm_control is quiet. ``dm_control.mujoco`` picks its OpenGL backend when it is first
imported: with ``MUJOCO_GL`` unset (or ``glfw``) it calls ``glfw.init()``, which without a
display makes pyGLFW print ``GLFWError: (65550) ... The DISPLAY environment variable is
missing`` as a warning. The suite imports dm_control here, first (``biped_mj.suite`` imports
this module before :mod:`~biped_mj.suite.taga_biped`), with GLFW's errors ignored for that
import only: the backend dm_control picks is the same as before (GLFW, which then fails to
render without a display, as it did), only the warning is gone.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__: list[str] = []


@contextlib.contextmanager
def _glfw_errors_ignored() -> Iterator[object | None]:
    """GLFW's errors neither raised nor warned while the block runs (yields the glfw module,
    or None where pyGLFW cannot load its library)."""
    try:
        import glfw
    except (ImportError, OSError):  # no GLFW library: nothing can warn either
        yield None
        return
    previous = glfw.ERROR_REPORTING
    glfw.ERROR_REPORTING = "ignore"
    try:
        yield glfw
    finally:
        glfw.ERROR_REPORTING = previous


# dm_control picks its GL backend now, at its first import: without GLFW's warning
with _glfw_errors_ignored():
    import dm_control.mujoco  # noqa: F401
