"""A reinforcement-learning baseline: PPO (Stable-Baselines3) on the batched vector env.

Two variants (docs/rl.md):

* ``scratch``: the policy's action is the six torques Tr1..Tr6 (the env's unit scaling,
  ``biped_mj.gym.core.TORQUE_SCALE``), no CPG;
* ``residual``: the action is added to Taga's CPG torque at every physics step (the env's
  ``cpg="residual"``), so a zero action is the CPG's own walk.

Training (:func:`train`) runs SB3's ``PPO`` with an MLP policy on :class:`Sb3VecEnv` (one
``mujoco.batch`` for all environments), observations (and rewards) normalised by SB3's
``VecNormalize``. Episodes draw their configuration uniformly from the (u0, ramp) points of
a paper grid (``train``: the paper's training grid, level ground, nominal mass), end at the
paper's success test (terminated) or at 10 s (truncated), and are rewarded as the env
documents (forward progress, alive bonus, torque cost; docs/gym.md): nothing in the reward
knows the success test's thresholds.

Every ``save_every`` env-steps the run writes a self-describing policy checkpoint
``ckpt_step<N>.pt`` (the policy's weights and constructor arguments, the observation
normaliser, the env settings, the training settings and provenance) and a learning-curve row
(walks of the deterministic policy on ``curve_grid``, default ``sub4_val``, same physics),
and the resumable state (SB3's ``resume.zip`` with the optimizer, and the normaliser). A rerun
with the same settings continues from the last saved state (the episodes in flight are
restarted, so a resumed run is not bit-identical to an uninterrupted one; an uninterrupted run
is deterministic for its seed).

A checkpoint is a controller like the others: :class:`Policy` maps observations (k, D) to
actions (k, 6); :func:`evaluate_policy` runs it on configurations through the vector env and
returns the sweeps' result rows (the paper's verdict of each 10 s run), so that
``biped-mj eval --pipeline policy`` writes the same result files as every other pipeline.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.grid import grid_configs, is_grid_name
from biped_mj.files import atomic_path, atomic_write_text, plain, provenance, read_json
from biped_mj.gym import core
from biped_mj.physics.config import RunConfig

VARIANTS = ("scratch", "residual")
#: the observation's foot contacts (r_contact, l_contact; docs/gym.md)
CONTACT_COLUMNS = [i for i, (name, _, _) in enumerate(core.observation_layout("none"))
                   if name in ("r_contact", "l_contact")]  # fmt: skip
#: the gait counts start after the start-up (s)
GAIT_FROM = 1.0
#: the gait columns the policy's result files carry beside the sweeps' columns
GAIT_COLUMNS = ("touchdowns_r", "touchdowns_l")
#: the checkpoint file's format tag
FORMAT = "biped_mj.rl_policy/1"
#: the settings a resumed run must share with the saved one (the others may change: steps)
_RESUME_FIXED = ("variant", "num_envs", "physics", "grid", "seed", "n_steps", "batch_size",
                 "n_epochs", "learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef",
                 "net_arch", "log_std_init", "normalize", "forward_reward_weight",
                 "healthy_reward", "ctrl_cost_weight", "save_every", "curve_grid")  # fmt: skip


@dataclass(frozen=True)
class PPOSettings:
    """One PPO run. Steps are environment steps (10 ms of simulated time each).

    Attributes:
        variant: ``scratch`` (torques) or ``residual`` (added to the CPG's torque).
        steps: environment steps to train for (all environments together).
        num_envs: environments in the batch.
        physics: ``fast`` or ``exact`` (the env's physics mode).
        grid: episodes draw a (u0, ramp) point of this paper grid, uniformly.
        seed: seeds PPO (torch, NumPy) and the environments' generators.
        n_steps, batch_size, n_epochs, learning_rate, gamma, gae_lambda, clip_range, ent_coef:
            SB3 PPO's (``n_steps`` per environment per update).
        net_arch: the policy's and value function's hidden layers (tanh MLP).
        log_std_init: the initial log standard deviation of the Gaussian policy, in the
            action's unit scale (None: -2.5 for ``residual``, so that the CPG's walk is
            perturbed by about 0.08 x the torque scale at first, 0.0 for ``scratch``).
        normalize: observations and rewards through SB3's ``VecNormalize``.
        forward_reward_weight, healthy_reward, ctrl_cost_weight: the env's reward terms.
        save_every: env-steps between checkpoints and learning-curve points.
        curve_grid: the grid of the learning curve (deterministic policy, same physics).
        threads: torch's threads (1: one core, deterministic).
    """

    variant: str
    steps: int = 10_000_000
    num_envs: int = 64
    physics: str = "fast"
    grid: str = "train"
    seed: int = 0
    n_steps: int = 256
    batch_size: int = 4096
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (64, 64)
    log_std_init: float | None = None
    normalize: bool = True
    forward_reward_weight: float = 1.0
    healthy_reward: float = 0.1
    ctrl_cost_weight: float = 0.1
    save_every: int = 500_000
    curve_grid: str = "sub4_val"
    threads: int = 1

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise BipedError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        for name in ("steps", "num_envs", "n_steps", "batch_size", "n_epochs", "save_every",
                     "threads"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise BipedError(f"{name} must be a positive integer, got {v!r}")
        if self.physics not in ("fast", "exact"):
            raise BipedError(f"physics must be fast or exact, got {self.physics!r}")
        for name in ("grid", "curve_grid"):
            if not is_grid_name(getattr(self, name)):
                raise BipedError(f"{name}: unknown grid {getattr(self, name)!r}")
        if (self.n_steps * self.num_envs) % self.batch_size:
            raise BipedError(f"batch_size ({self.batch_size}) must divide n_steps x num_envs "
                             f"({self.n_steps * self.num_envs})")  # fmt: skip
        if self.log_std_init is None:
            object.__setattr__(self, "log_std_init",
                               -2.5 if self.variant == "residual" else 0.0)  # fmt: skip
        object.__setattr__(self, "net_arch", tuple(int(h) for h in self.net_arch))

    @property
    def cpg(self) -> str:
        return "residual" if self.variant == "residual" else "none"

    def env_kwargs(self) -> dict[str, Any]:
        """The vector env's keyword arguments (training and evaluation alike)."""
        return {"task": "walk", "cpg": self.cpg, "physics": self.physics,
                "forward_reward_weight": self.forward_reward_weight,
                "healthy_reward": self.healthy_reward,
                "ctrl_cost_weight": self.ctrl_cost_weight}  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["net_arch"] = list(self.net_arch)
        return d


# ----------------------------------------------------------------------------- the policy
@dataclass
class Policy:
    """A trained PPO policy as a batched controller: ``policy(obs)`` maps the env's
    observations (k, D) to its actions (k, 6), deterministically (the Gaussian's mean),
    after the training's observation normaliser.

    Attributes:
        path: the checkpoint file.
        metadata: the checkpoint's record (``settings``, ``env``, ``observation_names``,
            ``action_names``, ``env_steps``, ``provenance``, ...).
        net: SB3's ``ActorCriticPolicy`` (CPU, eval mode).
    """

    path: Path
    metadata: dict[str, Any]
    net: Any
    obs_mean: np.ndarray | None = None
    obs_var: np.ndarray | None = None
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    settings: PPOSettings = field(init=False)

    def __post_init__(self) -> None:
        s = dict(self.metadata["settings"])
        s["net_arch"] = tuple(s["net_arch"])
        self.settings = PPOSettings(**s)

    @property
    def cpg(self) -> str:
        return self.settings.cpg

    @property
    def env_steps(self) -> int:
        return int(self.metadata["env_steps"])

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_mean is None:
            return obs
        z = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        import torch

        from biped_mj.control.network import INFERENCE_THREADS, intra_op_threads

        x = torch.as_tensor(self.normalise(np.asarray(obs, np.float64)), dtype=torch.float32)
        # one intra-op thread, as the imitation networks' control steps: a 64-64 MLP over a
        # batch of at most a few hundred rows is slower on torch's spinning thread pool
        with torch.no_grad(), intra_op_threads(INFERENCE_THREADS):
            a = self.net._predict(x, deterministic=True).numpy().astype(np.float64)
        return np.clip(a, -1.0, 1.0)


def _policy_class():
    from stable_baselines3.common.policies import ActorCriticPolicy

    return ActorCriticPolicy


def save_policy(path: str | os.PathLike[str], model: Any, vecnorm: Any, settings: PPOSettings,
                env_steps: int, extra: dict[str, Any] | None = None) -> None:  # fmt: skip
    """Write a self-describing policy checkpoint (atomically)."""
    import stable_baselines3
    import torch

    env = model.get_env()
    while hasattr(env, "venv"):  # VecNormalize -> VecMonitor -> Sb3VecEnv
        env = env.venv
    ve = env.env
    meta = {
        "format": FORMAT, "kind": "rl_policy", "algorithm": "PPO",
        "settings": settings.to_dict(), "env": settings.env_kwargs(),
        "env_steps": int(env_steps),
        "observation_names": list(ve.observation_names),
        "observation_units": list(ve.observation_units),
        "action_names": list(ve.action_names),
        "torque_scale": list(ve.settings.torque_scale),
        "stable_baselines3": stable_baselines3.__version__,
        "policy_kwargs": {"net_arch": list(settings.net_arch),
                          "log_std_init": settings.log_std_init},
        "provenance": provenance(),
        **(extra or {}),
    }  # fmt: skip
    doc: dict[str, Any] = {"metadata": plain(meta),
                           "state_dict": model.policy.state_dict()}  # fmt: skip
    if vecnorm is not None:
        # tensors, not NumPy arrays: the file loads with torch.load(weights_only=True)
        doc["obs_rms"] = {"mean": torch.as_tensor(np.asarray(vecnorm.obs_rms.mean)),
                          "var": torch.as_tensor(np.asarray(vecnorm.obs_rms.var)),
                          "count": float(vecnorm.obs_rms.count)}  # fmt: skip
        doc["clip_obs"], doc["epsilon"] = float(vecnorm.clip_obs), float(vecnorm.epsilon)
    with atomic_path(path) as tmp:
        torch.save(doc, tmp)


def resolve_policy(path: str | os.PathLike[str]) -> Path:
    """A policy checkpoint file, or a run directory's ``selected.pt`` (else its last
    ``ckpt_step*.pt``)."""
    p = Path(path)
    if p.is_dir():
        if (p / "selected.pt").is_file():
            return p / "selected.pt"
        found = list_policy_checkpoints(p)
        if not found:
            raise FileNotFoundError(f"{p}: a directory without policy checkpoints "
                                    f"(ckpt_step*.pt)")  # fmt: skip
        return found[-1][1]
    if not p.is_file():
        raise FileNotFoundError(f"no policy checkpoint at {p}")
    return p


def load_policy(path: str | os.PathLike[str]) -> Policy:
    """Read a policy checkpoint (a file, or a run directory: :func:`resolve_policy`).

    Raises:
        FileNotFoundError: no such file.
        BipedError: the file is not a policy checkpoint of this module.
    """
    import torch
    from gymnasium import spaces

    p = resolve_policy(path)
    try:
        doc = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001  (an imitation checkpoint holds other objects)
        raise BipedError(f"{p}: not an RL policy checkpoint, or not readable "
                         f"({type(e).__name__}; the imitation networks run with --pipeline "
                         f"torque, nn+pid or nn+nn)") from None
    meta = doc.get("metadata", {}) if isinstance(doc, dict) else {}
    if meta.get("format") != FORMAT:
        raise BipedError(f"{p}: not an RL policy checkpoint (format {meta.get('format')!r}; "
                         f"the imitation networks run with --pipeline torque, nn+pid or "
                         f"nn+nn)")  # fmt: skip
    d = len(meta["observation_names"])
    obs_space = spaces.Box(-np.inf, np.inf, (d,), np.float32)
    act_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
    kw = meta["policy_kwargs"]
    net = _policy_class()(obs_space, act_space, lambda _: 0.0,
                          net_arch=list(kw["net_arch"]), log_std_init=kw["log_std_init"])
    net.load_state_dict(doc["state_dict"])
    net.eval()
    rms = doc.get("obs_rms")
    return Policy(p, meta, net,
                  None if rms is None else np.asarray(rms["mean"].numpy(), np.float64),
                  None if rms is None else np.asarray(rms["var"].numpy(), np.float64),
                  float(doc.get("clip_obs", 10.0)), float(doc.get("epsilon", 1e-8)))


def list_policy_checkpoints(run_dir: str | os.PathLike[str]) -> list[tuple[int, Path]]:
    """``(env_steps, path)`` of a run's ``ckpt_step*.pt``, in order."""
    out = []
    for f in Path(run_dir).glob("ckpt_step*.pt"):
        try:
            out.append((int(f.stem.removeprefix("ckpt_step")), f))
        except ValueError:
            continue
    return sorted(out)


# ----------------------------------------------------------------------------- evaluation
def evaluate_policy(policy: Policy | Callable[[np.ndarray], np.ndarray],
                    configs: Sequence[RunConfig], *, cpg: str | None = None,
                    physics: str | None = None, num_envs: int = 256,
                    env_kwargs: dict[str, Any] | None = None,
                    progress: Callable[[int], None] | None = None,
                    ) -> list[dict[str, Any]]:
    """The paper's success test of ``policy`` on every configuration: each run 10 s from the
    paper's initial state in the vector env (the policy's own env settings; ``physics`` may
    differ from the training's), judged as the sweeps judge. Returns one result row per
    configuration, in order: the configuration's fields and ``success``, ``reason``,
    ``mean_speed`` (m/s), ``min_height`` (m), ``max_jump`` (m), ``t_fail`` (s, failures),
    and the gait's ``touchdowns_r``, ``touchdowns_l``: how often each foot came down (its
    contact began) after the first second (:data:`GAIT_FROM`), which tells a two-legged gait
    from a hop on one leg (the success test does not). ``progress(k)`` is called with the
    number of configurations finished so far."""
    from biped_mj.gym.vector import TagaBipedVectorEnv

    kwargs = dict(policy.settings.env_kwargs()) if isinstance(policy, Policy) else {}
    kwargs.update(env_kwargs or {})
    if cpg is not None:
        kwargs["cpg"] = cpg
    if physics is not None:
        kwargs["physics"] = physics
    rows: list[dict[str, Any]] = []
    for start in range(0, len(configs), num_envs):
        chunk = list(configs[start:start + num_envs])
        k = len(chunk)
        env = TagaBipedVectorEnv(k, **kwargs)
        obs, _ = env.reset(seed=0, options={"config": chunk})
        out: list[dict[str, Any] | None] = [None] * k
        done = np.zeros(k, dtype=bool)
        contact = obs[:, CONTACT_COLUMNS] > 0.5
        downs = np.zeros((k, 2), dtype=np.int64)
        step = 0
        while not done.all():
            obs, _, term, trunc, info = env.step(policy(obs))
            step += 1
            now = obs[:, CONTACT_COLUMNS] > 0.5
            if step * core.STEP_SECONDS > GAIT_FROM:
                downs[~done] += (now & ~contact)[~done]
            contact = now
            ended = (term | trunc) & ~done
            extremes = env.episode_extremes() if ended.any() else {}
            for i in np.flatnonzero(ended):
                out[i] = {**chunk[i].to_dict(), "success": int(bool(info["success"][i])),
                          "reason": str(info["reason"][i]),
                          "mean_speed": float(info["mean_speed"][i]),
                          "min_height": float(extremes["min_height"][i]),
                          "max_jump": float(extremes["max_jump"][i]),
                          "t_fail": float(info["t_fail"][i]) if term[i] else None,
                          "touchdowns_r": int(downs[i, 0]),
                          "touchdowns_l": int(downs[i, 1])}  # fmt: skip
            done |= ended
        env.close()
        rows += out  # type: ignore[arg-type]
        if progress is not None:
            progress(len(rows))
    return rows


def walks(rows: Sequence[dict[str, Any]]) -> int:
    return int(sum(int(r["success"]) for r in rows))


# ----------------------------------------------------------------------------- training
CURVE_COLUMNS = ("env_steps", "walks", "configs", "episodes", "train_success",
                 "mean_episode_reward", "mean_episode_steps", "wall_s", "cpu_s",
                 "checkpoint")  # fmt: skip


def _read_curve(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _write_curve(path: Path, rows: list[dict[str, Any]]) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(CURVE_COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in CURVE_COLUMNS})


def train(settings: PPOSettings, out: str | os.PathLike[str],
          log: Callable[[str], None] = print, progress: bool = True) -> dict[str, Any]:
    """Train (or resume) a PPO run in ``out``; returns the run record (``run.json``).

    Raises:
        BipedError: ``out`` holds a run with other fixed settings (the field is named).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from biped_mj.gym.sb3 import Sb3VecEnv

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run_file = out / "run.json"
    if run_file.is_file():
        saved = read_json(run_file, "RL run record")["settings"]
        now = settings.to_dict()
        for key in _RESUME_FIXED:
            if saved.get(key) != now.get(key):
                raise BipedError(f"{out}: holds a run with {key} {saved.get(key)!r}, not "
                                 f"{now.get(key)!r}; use another --out or the same "
                                 f"settings")  # fmt: skip
    torch.set_num_threads(settings.threads)
    curve_path = out / "curve.csv"
    curve = _read_curve(curve_path)
    venv = VecMonitor(Sb3VecEnv(settings.num_envs, seed=settings.seed,
                                options={"grid": settings.grid}, **settings.env_kwargs()))
    resume = out / "resume.zip"
    norm_file = out / "vecnormalize.pkl"
    if settings.normalize:
        venv = (VecNormalize.load(str(norm_file), venv) if norm_file.is_file() and resume.is_file()
                else VecNormalize(venv, gamma=settings.gamma))
    vecnorm = venv if settings.normalize else None
    ppo_kw = dict(n_steps=settings.n_steps, batch_size=settings.batch_size,
                  n_epochs=settings.n_epochs, learning_rate=settings.learning_rate,
                  gamma=settings.gamma, gae_lambda=settings.gae_lambda,
                  clip_range=settings.clip_range, ent_coef=settings.ent_coef,
                  seed=settings.seed, device="cpu", verbose=0)  # fmt: skip
    if resume.is_file():
        model = PPO.load(str(resume), env=venv, device="cpu")
        log(f"resuming {out} at {model.num_timesteps:,} env-steps")
    else:
        model = PPO("MlpPolicy", venv,
                    policy_kwargs={"net_arch": list(settings.net_arch),
                                   "log_std_init": settings.log_std_init},
                    **ppo_kw)  # fmt: skip
    base_wall = float(curve[-1]["wall_s"]) if curve else 0.0
    base_cpu = float(curve[-1]["cpu_s"]) if curve else 0.0
    t0, c0 = time.time(), time.process_time()
    curve_configs = grid_configs(settings.curve_grid)
    record = {"settings": settings.to_dict(), "env": settings.env_kwargs(),
              "episode_configs": f"uniform over the (u0, ramp) points of the {settings.grid} "
                                 f"grid (level ground, nominal mass, no torque limit)",
              "provenance": provenance()}  # fmt: skip
    atomic_write_text(run_file, _json(record))

    class Saver(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next = (model.num_timesteps // settings.save_every + 1) * settings.save_every
            self.ep_success: list[int] = []
            self.ep_reward: list[float] = []
            self.ep_len: list[int] = []
            self.bar = None

        def _on_training_start(self) -> None:
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(total=settings.steps, initial=model.num_timesteps,
                                unit="step", unit_scale=True, desc=f"ppo {settings.variant}")

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.ep_success.append(int(bool(info.get("success", False))))
                    self.ep_reward.append(float(info["episode"]["r"]))
                    self.ep_len.append(int(info["episode"]["l"]))
            if self.bar is not None:
                self.bar.update(settings.num_envs)
            if self.num_timesteps >= self.next:
                self.save_point()
                self.next += settings.save_every
            return True

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

        def save_point(self) -> None:
            n = self.num_timesteps
            name = f"ckpt_step{n:010d}.pt"
            save_policy(out / name, model, vecnorm, settings, n)
            with atomic_path(resume, suffix=".zip") as tmp:
                model.save(str(tmp))
            if vecnorm is not None:
                with atomic_path(norm_file) as tmp:
                    vecnorm.save(str(tmp))
            pol = load_policy(out / name)
            rows = evaluate_policy(pol, curve_configs)
            eps = len(self.ep_success)
            row = {"env_steps": n, "walks": walks(rows), "configs": len(rows),
                   "episodes": eps,
                   "train_success": f"{np.mean(self.ep_success):.4f}" if eps else "",
                   "mean_episode_reward": f"{np.mean(self.ep_reward):.3f}" if eps else "",
                   "mean_episode_steps": f"{np.mean(self.ep_len):.1f}" if eps else "",
                   "wall_s": f"{base_wall + time.time() - t0:.1f}",
                   "cpu_s": f"{base_cpu + time.process_time() - c0:.1f}",
                   "checkpoint": name}  # fmt: skip
            curve.append(row)
            _write_curve(curve_path, curve)
            msg = (f"{n:>11,} env-steps: {row['walks']}/{len(rows)} walks on "
                   f"{settings.curve_grid}; episodes {eps}, train success "
                   f"{row['train_success']}, mean length {row['mean_episode_steps']}")
            (self.bar.write if self.bar is not None else log)(msg)
            self.ep_success, self.ep_reward, self.ep_len = [], [], []

    remaining = settings.steps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Saver(), reset_num_timesteps=False,
                    progress_bar=False)
    venv.close()
    record["env_steps"] = int(model.num_timesteps)
    record["wall_s"] = float(curve[-1]["wall_s"]) if curve else 0.0
    record["cpu_s"] = float(curve[-1]["cpu_s"]) if curve else 0.0
    atomic_write_text(run_file, _json(record))
    return record


def _json(doc: Any) -> str:
    import json

    return json.dumps(plain(doc), indent=2) + "\n"


def curve_rows(run_dir: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """A run's learning curve (``curve.csv``), numbers parsed."""
    from biped_mj.files import read_number_csv

    return read_number_csv(Path(run_dir) / "curve.csv")


# ----------------------------------------------------------------------------- result files
def policy_job(policy: Policy, label: str, configs: Sequence[RunConfig], physics: Any,
               seconds: float) -> dict[str, Any]:  # fmt: skip
    """What identifies one evaluation of a policy (its results header; a rerun of the same
    job reuses the file)."""
    from biped_mj.experiments.evaluation import config_digest
    from biped_mj.files import sha256_file, shown_path

    mode = physics.to_dict() if hasattr(physics, "to_dict") else {"mode": str(physics)}
    return plain({"pipeline": "policy", "checkpoint": shown_path(policy.path),
                  "checkpoint_sha256": sha256_file(policy.path),
                  "variant": policy.settings.variant, "env_steps": policy.env_steps,
                  "set": label, "n": len(configs), "configs_sha1": config_digest(list(configs)),
                  "seconds": float(seconds), "physics": mode})  # fmt: skip


def evaluate_to_file(policy: Policy, label: str, configs: Sequence[RunConfig], out: Path,
                     physics: Any, seconds: float = core.TIME_LIMIT, num_envs: int = 256,
                     reuse: bool = True,
                     progress: Callable[[int], None] | None = None,
                     ) -> tuple[list[dict], bool]:
    """Evaluate ``policy`` on ``configs`` and write the sweeps' result file ``out`` (CSV or
    HDF5, atomically, provenance and the job in its header); with ``reuse``, a file of the
    same job is read instead. Returns ``(rows, reused)``."""
    from biped_mj.experiments.grid import GridResult, read_header, read_results, write_results

    job = policy_job(policy, label, configs, physics, seconds)
    if reuse and out.exists() and read_header(out).get("job") == job:
        return read_results(out), True
    t0 = time.time()
    rows = evaluate_policy(policy, configs, physics=physics, num_envs=num_envs,
                           env_kwargs={"time_limit": float(seconds)}, progress=progress)
    wall = time.time() - t0
    meta = {**provenance(), "job": job, "wall_seconds": round(wall, 2)}
    write_results(out, GridResult(list(configs), rows, wall, 0), meta, GAIT_COLUMNS)
    return rows, False


def select_policy(run_dir: str | os.PathLike[str], sets: Sequence[tuple[str, list]],
                  physics: Any, table: Path | None = None,
                  final_sets: Sequence[tuple[str, list]] = (), seconds: float = core.TIME_LIMIT,
                  first: int = 0, log: Callable[[str], None] = print,
                  ) -> dict[str, Any]:
    """Select a run's checkpoint as the imitation networks are selected: the one whose
    deterministic policy walks the most configurations of ``sets`` (summed; ties: the
    earliest), in ``physics``. Every checkpoint's results are kept in ``RUN/eval/`` (a rerun
    reuses them); writes the table (``RUN/selection.csv``), ``RUN/selected.pt`` (a copy of
    the chosen checkpoint) and ``RUN/selected.json`` (the record), then evaluates the
    selected policy on ``final_sets``. Returns the record."""
    import shutil

    from biped_mj.experiments.evaluation import most_walks, selection_criterion

    run_dir = Path(run_dir)
    found = [(n, p) for n, p in list_policy_checkpoints(run_dir) if n >= first]
    if not found:
        raise BipedError(f"{run_dir}: no policy checkpoints (ckpt_step*.pt) to select from")
    table = table or run_dir / "selection.csv"
    labels = [lb for lb, _ in sets]
    out_rows = []
    for n, path in found:
        pol = load_policy(path)
        row: dict[str, Any] = {"env_steps": n, "checkpoint": path.name}
        for lb, cfgs in sets:
            rows, _ = evaluate_to_file(pol, lb, cfgs, run_dir / "eval" / f"{lb}_{path.stem}.csv",
                                       physics, seconds)  # fmt: skip
            row[f"{lb}_walks"], row[f"{lb}_n"] = walks(rows), len(rows)
        log(f"  {path.name}: " + ", ".join(f"{lb} {row[f'{lb}_walks']}/{row[f'{lb}_n']}"
                                           for lb in labels))  # fmt: skip
        out_rows.append(row)
    best = most_walks(out_rows, labels, "env_steps")
    cols = ["env_steps", "checkpoint"] + [f"{lb}_{k}" for lb in labels for k in ("walks", "n")]
    with atomic_path(table) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(out_rows)
    src = run_dir / best["checkpoint"]
    with atomic_path(run_dir / "selected.pt") as tmp:
        shutil.copyfile(src, tmp)
    pol = load_policy(run_dir / "selected.pt")
    mode = physics.to_dict() if hasattr(physics, "to_dict") else {"mode": str(physics)}
    record: dict[str, Any] = {
        "kind": "rl_policy_selection", "variant": pol.settings.variant,
        "criterion": selection_criterion("checkpoint"),
        "env_steps": best["env_steps"], "checkpoint": best["checkpoint"],
        "selection": {lb: {"walks": best[f"{lb}_walks"], "n": best[f"{lb}_n"]} for lb in labels},
        "physics": mode, "seconds": float(seconds), "candidates": len(out_rows),
        "settings": pol.metadata["settings"], "provenance": provenance(),
    }  # fmt: skip
    finals = {}
    for lb, cfgs in final_sets:
        rows, _ = evaluate_to_file(pol, lb, cfgs, run_dir / "eval" / f"{lb}_selected.csv",
                                   physics, seconds)  # fmt: skip
        finals[lb] = {"walks": walks(rows), "n": len(rows)}
        log(f"  selected on {lb}: {walks(rows)}/{len(rows)}")
    record["final"] = finals
    atomic_write_text(run_dir / "selected.json", _json(record))
    log(f"selected {best['checkpoint']} ({best['env_steps']:,} env-steps): "
        + ", ".join(f"{lb} {best[f'{lb}_walks']}/{best[f'{lb}_n']}" for lb in labels)
        + f"; wrote {table}, {run_dir / 'selected.pt'}, {run_dir / 'selected.json'}")
    return record


# ----------------------------------------------------------------------------- one rollout
def policy_rollout(policy: Policy, config: RunConfig, physics: Any = None,
                   seconds: float = core.TIME_LIMIT,
                   progress: Callable[[int], None] | None = None,
                   ) -> dict[str, np.ndarray]:
    """One episode of ``policy`` on ``config`` as a rollout trajectory (the arrays
    ``biped-mj rollout`` writes: ``t`` (s), maximal coordinates ``x``, ``xd``, ``q``, ``qd``,
    ``torque`` (N m), ``ground_force`` (N), the CPG's ``cpg_u``, ``cpg_v`` in the residual
    variant, and ``meta``), sampled at every 10 ms env step from the start, so that ``video
    traj.npz`` and ``rerun traj.npz`` show it. ``torque`` is the policy's action in N m (in
    the residual variant the correction added to the CPG's torque, which ``meta`` says).
    The run ends at the paper's success test or at ``seconds``."""
    import json

    from biped_mj.gym.vector import TagaBipedVectorEnv
    from biped_mj.physics.geometry import q_to_x
    from biped_mj.physics.params import BodyParams

    kwargs = dict(policy.settings.env_kwargs(), time_limit=float(seconds))
    if physics is not None:
        kwargs["physics"] = physics
    env = TagaBipedVectorEnv(1, **kwargs)
    obs, _ = env.reset(seed=0, options={"config": [config]})
    rec: dict[str, list] = {k: [] for k in ("t", "q", "qd", "torque", "ground_force",
                                             "cpg_u", "cpg_v")}  # fmt: skip

    def keep(t: float, action: np.ndarray) -> None:
        body = env.body_state()
        rec["t"].append(t)
        rec["q"].append(body["q"][0])
        rec["qd"].append(body["qd"][0])
        rec["ground_force"].append(body["ground_force"][0])
        rec["torque"].append(core.torques(action, env.settings, 1)[0])
        if env.settings.residual:
            rec["cpg_u"].append(obs[0, 27:39].copy())
            rec["cpg_v"].append(obs[0, 39:51].copy())

    t, steps, info = 0.0, 0, {}
    while True:
        action = policy(obs)
        keep(t, action)
        obs, _, term, trunc, info = env.step(action)
        steps += 1
        t = steps * core.STEP_SECONDS
        if progress is not None:
            progress(steps)
        if term[0] or trunc[0]:
            keep(t, action)
            break
    extremes = env.episode_extremes()
    verdict = {"success": bool(info["success"][0]), "reason": str(info["reason"][0]),
               "mean_speed": float(info["mean_speed"][0]),
               "min_height": float(extremes["min_height"][0]),
               "max_jump": float(extremes["max_jump"][0]),
               "t_fail": float(info["t_fail"][0]) if term[0] else None}  # fmt: skip
    env.close()
    q, qd = np.array(rec["q"]), np.array(rec["qd"])
    x, xd = q_to_x(q, qd, BodyParams())
    traj: dict[str, np.ndarray] = {"t": np.array(rec["t"]), "x": x, "xd": xd, "q": q, "qd": qd,
                                   "torque": np.array(rec["torque"]),
                                   "ground_force": np.array(rec["ground_force"])}  # fmt: skip
    if rec["cpg_u"]:
        traj["cpg_u"], traj["cpg_v"] = np.array(rec["cpg_u"]), np.array(rec["cpg_v"])
    from biped_mj.files import shown_path

    mode = env.settings.physics
    meta = {**config.to_dict(), "engine": "mujoco", "controller": f"policy ({policy.cpg})",
            "checkpoint": shown_path(policy.path), "variant": policy.settings.variant,
            "env_steps": policy.env_steps, "seconds": float(seconds), "dt": mode.dt,
            "physics": mode.to_dict(), "every": "one sample per 10 ms env step",
            "torque": "the policy's action in N m" + (" (the correction added to the CPG's "
                                                       "torque)" if policy.cpg == "residual"
                                                       else ""),
            "success": verdict}  # fmt: skip
    traj["meta"] = np.array(json.dumps(plain(meta)))
    return traj
