"""Test-wide settings: off-screen rendering through EGL, whichever test imports MuJoCo first.

``make test`` exports ``MUJOCO_GL=egl``; a bare ``pytest`` would otherwise let dm_control pick
its default GL backend when a suite test runs before a video test, and two backends in one
process abort the renderer.
"""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")



@pytest.fixture
def one_torch_thread():
    """Tiny tensors: one intra-op torch thread is faster, and immune to a busy second core.
    Modules that train use it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
