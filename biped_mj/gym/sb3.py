"""Stable-Baselines3's ``VecEnv`` over the batched Gymnasium vector environment.

SB3 (2.9) steps a :class:`stable_baselines3.common.vec_env.VecEnv`, whose autoreset is the
same-step kind: an environment that is done returns the next episode's first observation at
once, with the last one in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` set where the episode was cut by the time limit (so PPO
bootstraps its value there). SB3 has no adapter from a Gymnasium 1.x ``VectorEnv``, so
:class:`Sb3VecEnv` is one, over :class:`~biped_mj.gym.vector.TagaBipedVectorEnv` run with
``autoreset_mode=SAME_STEP``: one ``mujoco.batch`` and the compiled step for all environments,
not SB3's ``DummyVecEnv`` of single environments.

Each ``infos[i]`` of an ended episode also carries the paper's verdict, ``success`` and
``reason`` (docs/gym.md, "Episode end"), and ``config``, the episode's configuration.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from biped_mj.gym.vector import TagaBipedVectorEnv

#: the per-environment info keys copied into SB3's list of dicts
_INFO_KEYS = ("time", "mean_speed", "success", "reason", "t_fail", "reward_forward",
              "reward_healthy", "reward_ctrl")  # fmt: skip


def _row(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Environment ``i``'s entries of a batched Gymnasium info (those its masks hold)."""
    out: dict[str, Any] = {}
    for key in _INFO_KEYS:
        if key in info and info[f"_{key}"][i]:
            v = info[key][i]
            out[key] = v.item() if isinstance(v, np.generic) else v
    cfg = info.get("config")
    if cfg is not None:
        out["config"] = {k: cfg[k][i] for k in cfg if not k.startswith("_")}
    return out


class Sb3VecEnv(VecEnv):
    """``TagaBipedVectorEnv(num_envs, **kwargs)`` as an SB3 ``VecEnv`` (float32 arrays out).

    Args:
        num_envs: the number of environments (one batch).
        seed: the generators' seed (environment i gets ``seed + i``), used at the first
            ``reset``; SB3's ``seed()`` may replace it.
        **kwargs: :class:`TagaBipedVectorEnv`'s arguments (``task``, ``cpg``, ``physics``,
            ``options``, the reward weights, ...); ``autoreset_mode`` is SAME_STEP here.
    """

    def __init__(self, num_envs: int, seed: int | None = None, **kwargs: Any) -> None:
        kwargs.pop("autoreset_mode", None)
        self.env = TagaBipedVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        obs_space = self.env.single_observation_space
        self.render_mode = None
        super().__init__(num_envs, obs_space, self.env.single_action_space)
        self._first_seed = seed
        self._actions: np.ndarray | None = None

    # -------------------------------------------------------------- the VecEnv interface
    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed: Any = None
        if any(s is not None for s in seeds):
            seed = list(seeds)
        elif self._first_seed is not None:
            seed, self._first_seed = self._first_seed, None
        obs, info = self.env.reset(seed=seed)
        self.reset_infos = [_row(info, i) for i in range(self.num_envs)]
        self._reset_seeds()
        return obs.astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        done = terminated | truncated
        infos = [_row(info, i) for i in range(self.num_envs)]
        if done.any():
            final = info["final_info"]
            for i in np.flatnonzero(done):
                row = _row(final, int(i))
                row["terminal_observation"] = info["final_obs"][i].astype(np.float32)
                row["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                infos[i] = row
        return obs.astype(np.float32), reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name, None)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None,
                   **kwargs: Any) -> list[Any]:  # fmt: skip
        out = getattr(self.env, method_name)(*args, **kwargs)
        return [out] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            return [None] * self.num_envs
        self._seeds = [seed + i for i in range(self.num_envs)]
        return list(self._seeds)
