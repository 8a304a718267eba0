"""Windows: whether this process can open one, and dm_control imported without GLFW's noise.

Both viewers (dm_control's, :mod:`biped_mj.suite.viewer`, and MuJoCo's,
:mod:`biped_mj.suite.native`) open a GLFW window. :func:`require_display` is the one check that
one can be opened here, shared by their entry points (``biped-mj view``,
``python -m biped_mj.suite``) and the launchers themselves: without a display it raises a
:class:`~biped_mj.errors.UsageError` whose message the entry points print in one line (exit
status 2), instead of the viewers' ``RuntimeError: Failed to create window`` traceback.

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
import os
from collections.abc import Iterator

from biped_mj.errors import UsageError

__all__ = ["NO_DISPLAY_HINT", "display_problem", "require_display"]

#: what to do without a display (the end of :func:`require_display`'s message)
NO_DISPLAY_HINT = ("run under a desktop or Xvfb, or record one with `biped-mj video` / "
                   "`biped-mj rerun`")  # fmt: skip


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


def display_problem() -> str | None:
    """Why no window can be opened in this process (None: one can): no ``DISPLAY`` (or
    ``WAYLAND_DISPLAY``), or GLFW cannot open the one named (its own error)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        return "DISPLAY is not set"
    with _glfw_errors_ignored() as glfw:
        if glfw is None:
            return "the GLFW library cannot be loaded"
        if glfw.init():  # idempotent; the viewers initialise it again
            return None
        code, description = glfw.get_error()
    text = description.decode(errors="replace") if isinstance(description, bytes) else ""
    return f"GLFW cannot open it: {text or f'error {code}'}"


def require_display() -> None:
    """Raise :class:`~biped_mj.errors.UsageError` (one line) if no window can be opened."""
    problem = display_problem()
    if problem is not None:
        raise UsageError(f"the viewers need a display ({problem}): {NO_DISPLAY_HINT}")
