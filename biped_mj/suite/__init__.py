"""Taga's biped as a dm_control-style suite: ``load("taga_biped", task_name, task_kwargs)``.

Mirrors ``dm_control.suite``: ``load``/``build_environment``, ``ALL_TASKS`` ((domain, task)
pairs), ``TASKS_BY_DOMAIN`` and the tag subsets. One domain, ``taga_biped`` (module
:mod:`biped_mj.suite.taga_biped`), with the tasks ``walk`` (level), ``ramp`` (``ramp_deg``)
and ``rough`` (``roughness``, ``terrain_seed``). Unlike dm_control, a task_kwargs key that the
task does not take raises :class:`~biped_mj.errors.BipedError` here (a ``ValueError``, not
dm_control's TypeError), and so does a bad value (the per-simulation settings are checked by
:class:`biped_mj.physics.config.RunConfig`, as everywhere in biped_mj).

Example::

    from biped_mj import suite
    env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True, "u0": 4.0})
    policy = suite.cpg_policy(env)
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(policy(time_step))
"""

from __future__ import annotations

import collections
import inspect

from biped_mj.errors import BipedError

# display first: it imports dm_control, whose GL backend probe would warn without a display
from biped_mj.suite import display, taga_biped
from biped_mj.suite.taga_biped import BipedConfig, Physics, Walk, cpg_policy, make_physics

__all__ = [
    "ALL_TASKS", "BENCHMARKING", "TASKS_BY_DOMAIN", "BipedConfig", "Physics", "Walk",
    "build_environment", "cpg_policy", "display", "load", "make_physics", "taga_biped",
]  # fmt: skip

_DOMAINS = {"taga_biped": taga_biped}


def _get_tasks(tag):
    """A sequence of (domain name, task name) pairs for the given tag (None = all)."""
    result = []
    for domain_name in sorted(_DOMAINS):
        domain = _DOMAINS[domain_name]
        tasks = domain.SUITE if tag is None else domain.SUITE.tagged(tag)
        for task_name in tasks.keys():
            result.append((domain_name, task_name))
    return tuple(result)


def _get_tasks_by_domain(tasks):
    result = collections.defaultdict(list)
    for domain_name, task_name in tasks:
        result[domain_name].append(task_name)
    return {k: tuple(v) for k, v in result.items()}


ALL_TASKS = _get_tasks(tag=None)
BENCHMARKING = _get_tasks("benchmarking")
EXTRA = tuple(sorted(set(ALL_TASKS) - set(BENCHMARKING)))
TASKS_BY_DOMAIN = _get_tasks_by_domain(ALL_TASKS)


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None,
         visualize_reward=False):  # fmt: skip
    """Returns an environment from a domain name, task name and optional settings.

    Args:
      domain_name: "taga_biped".
      task_name: "walk", "ramp" or "rough".
      task_kwargs: optional dict of keyword arguments for the task factory.
      environment_kwargs: optional dict of keyword arguments for control.Environment.
      visualize_reward: colour the hip by the reward in rendered frames.

    Raises:
      BipedError (a ValueError): unknown domain, task or task_kwarg, or a bad task_kwarg
        value.
    """
    return build_environment(domain_name, task_name, task_kwargs, environment_kwargs,
                             visualize_reward)  # fmt: skip


def build_environment(domain_name, task_name, task_kwargs=None, environment_kwargs=None,
                      visualize_reward=False):  # fmt: skip
    """See :func:`load`."""
    if domain_name not in _DOMAINS:
        raise BipedError(
            f"Domain {domain_name!r} does not exist (known: {', '.join(sorted(_DOMAINS))})."
        )
    domain = _DOMAINS[domain_name]
    if task_name not in domain.SUITE:
        raise BipedError(
            f"Level {task_name!r} does not exist in domain {domain_name!r} "
            f"(known: {', '.join(domain.SUITE.keys())})."
        )
    factory = domain.SUITE[task_name]
    task_kwargs = dict(task_kwargs or {})
    accepted = set(inspect.signature(factory).parameters) - {"environment_kwargs"}
    unknown = sorted(set(task_kwargs) - accepted)
    if unknown:
        raise BipedError(
            f"unknown task_kwargs {unknown} for {domain_name}/{task_name} "
            f"(accepted: {', '.join(sorted(accepted))})"
        )
    if environment_kwargs is not None:
        task_kwargs["environment_kwargs"] = environment_kwargs
    env = factory(**task_kwargs)
    env.task.visualize_reward = visualize_reward
    return env
