"""Gymnasium environments of Taga's biped: the suite's tasks walk, ramp and rough.

Importing this package registers ``biped_mj/TagaBiped-walk-v0``, ``-ramp-v0`` and
``-rough-v0`` (named as the dm_control ports are, ``dm_control/walker-walk-v0``)::

    import gymnasium
    import biped_mj.gym

    env = gymnasium.make("biped_mj/TagaBiped-walk-v0", cpg="residual")
    # or, without the import: gymnasium.make("biped_mj.gym:biped_mj/TagaBiped-walk-v0")
    envs = gymnasium.make_vec("biped_mj/TagaBiped-walk-v0", num_envs=64,
                              vectorization_mode="vector_entry_point")

``make`` gives :class:`biped_mj.gym.env.TagaBipedEnv` (the suite's Physics, one simulation)
with a ``TimeLimit`` of 1000 steps (10 s; the env truncates there itself too); ``make_vec``
with ``vector_entry_point`` gives :class:`biped_mj.gym.vector.TagaBipedVectorEnv` (one
``mujoco.batch`` for all environments, the batched engine's compiled step). docs/gym.md
documents actions, observations, rewards, reset options and episode ends. The environment
modules are imported only when an environment is made.
"""

from __future__ import annotations

import gymnasium

from biped_mj.gym.core import MAX_EPISODE_STEPS, TASKS

NAMESPACE = "biped_mj"
#: the registered ids, task -> id
IDS = {task: f"{NAMESPACE}/TagaBiped-{task}-v0" for task in TASKS}


def _register() -> None:
    for task, env_id in IDS.items():
        if env_id in gymnasium.registry:  # a second import (importlib.reload) keeps the first
            continue
        gymnasium.register(
            id=env_id,
            entry_point="biped_mj.gym.env:TagaBipedEnv",
            vector_entry_point="biped_mj.gym.vector:TagaBipedVectorEnv",
            kwargs={"task": task},
            max_episode_steps=MAX_EPISODE_STEPS,
        )


_register()

__all__ = ["IDS", "NAMESPACE"]
