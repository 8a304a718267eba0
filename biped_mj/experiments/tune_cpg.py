"""CMA-ES search over the CPG's free parameters (``biped-mj tune-cpg``).

The paper's Remark 2 retunes its CPG by hand to widen the walkable ramps; here the search is
black-box: CMA-ES (the maintained ``cma`` package) over the torque multipliers p_* and the
feedback gains a1..a8, in log space around Taga's values (``x = log(value / taga)``, so every
parameter keeps its sign and the step size is relative), maximising

    score = success rate on the sub-grid + 0.1 x mean survival fraction (t_fail / T)

on a sub-grid of the training grid (the survival term breaks ties between candidates that walk
equally often and gives the search a slope where nothing walks yet). A whole CMA-ES generation
is simulated in one MuJoCo batch (candidates x configurations), so a generation costs one grid
sweep. After every generation the optimiser's state is pickled atomically beside the output, so
a long search resumes where it stopped. The best candidate is written as a preset JSON with its
provenance (search settings, seed, generations, score, date, package version).
"""

from __future__ import annotations

import math
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj import __version__
from biped_mj.errors import BipedError
from biped_mj.files import atomic_write_bytes, check_writable, differences, plain, provenance
from biped_mj.physics.config import PhysicsMode, RunConfig

#: parameters searched by default (the rest of the CPG stays at its preset's values)
FREE = ("p_hf", "p_he", "p_kf", "p_ke", "p_af", "p_ae",
        "a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8")  # fmt: skip


class CPGBank:
    """Several CPGs side by side in one batch: group g drives rows ``slices[g]``.

    A physics-rate controller for :class:`biped_mj.physics.mujoco_engine.MujocoEngine` (the
    reference
    needs one CPG per engine).
    """

    physics_rate = True

    def __init__(self, cpgs: list[Any]) -> None:
        self.cpgs = cpgs

    @property
    def u(self) -> np.ndarray:
        return np.concatenate([c.u for c in self.cpgs])

    @property
    def v(self) -> np.ndarray:
        return np.concatenate([c.v for c in self.cpgs])

    def step(self, theta, omega_shank, fg_vertical, dt, ids=None):
        out, start = [], 0
        for c in self.cpgs:
            sl = slice(start, start + c.n)
            out.append(c.step(theta[sl], omega_shank[sl], fg_vertical[sl], dt))
            start += c.n
        return np.concatenate(out)

    def select(self, keep) -> None:
        keep = np.asarray(keep)
        if keep.dtype != bool:
            mask = np.zeros(sum(c.n for c in self.cpgs), dtype=bool)
            mask[keep] = True
            keep = mask
        start = 0
        for c in self.cpgs:
            part = keep[start : start + c.n]
            start += c.n
            c.select(np.flatnonzero(part))


@dataclass
class TuneSettings:
    """Search settings (all recorded in the preset's provenance)."""

    free: tuple[str, ...] = FREE
    u0: tuple[float, ...] = (3.0, 4.75, 6.5, 8.25, 10.0)
    ramps: tuple[float, ...] = tuple(np.linspace(-7.0, 7.0, 8).round(4))
    seconds: float = 5.0
    sigma0: float = 0.15
    popsize: int = 10
    generations: int = 12
    seed: int = 1
    bound: float = 1.0  #: |log(value / start)| <= bound (a factor e)
    survival_weight: float = 0.1
    physics: PhysicsMode = PhysicsMode()  #: integrator and physics step of every evaluation

    def configs(self) -> list[RunConfig]:
        return [RunConfig(u0=float(u), ramp_deg=float(r)) for u in self.u0 for r in self.ramps]


@dataclass
class TuneState:
    settings: TuneSettings
    start: dict[str, float]
    es: Any
    generation: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    best_x: list[float] | None = None
    best_score: float = -math.inf


def candidate_params(base, settings: TuneSettings, start: dict[str, float], x: np.ndarray):
    vals = {k: start[k] * float(np.exp(xi)) for k, xi in zip(settings.free, x, strict=True)}
    return base.with_overrides(vals)


def evaluate_population(base, settings: TuneSettings, start, xs, body, options, nthread=0):
    """Scores and success rates of candidates xs (P, D), one MuJoCo batch for all of them."""
    from biped_mj.control.cpg import CPG
    from biped_mj.experiments.simulate import simulate
    from biped_mj.physics.config import make_engine

    cfgs = settings.configs()
    allcfg = cfgs * len(xs)
    cpgs = [CPG(candidate_params(base, settings, start, x), n=len(cfgs),
                u0=np.array([c.u0 for c in cfgs]), options=options) for x in xs]  # fmt: skip
    phys = getattr(settings, "physics", PhysicsMode())  # a search state saved before modes existed
    eng = make_engine("mujoco", allcfg, body, options, phys.dt, integrator=phys.integrator,
                      nthread=nthread)
    res = simulate(eng, CPGBank(cpgs), settings.seconds).success
    ok = res.success.reshape(len(xs), len(cfgs))
    tf = np.where(np.isnan(res.t_fail), settings.seconds, res.t_fail)
    surv = np.minimum(tf / settings.seconds, 1.0).reshape(len(xs), len(cfgs))
    rate = ok.mean(axis=1)
    return rate + settings.survival_weight * surv.mean(axis=1), rate


def tune(
    out: Path,
    settings: TuneSettings,
    base,
    body,
    options,
    resume: bool = True,
    nthread: int = 0,
    log=print,
) -> TuneState:
    """Run (or resume) the search; writes ``out`` (preset JSON) and ``out``.state.pkl."""
    import cma

    if int(nthread) != nthread or nthread < 0:
        raise BipedError(f"threads must be an integer >= 0, got {nthread!r}")
    out = check_writable(out, "preset output")
    state_path = out.with_name(out.name + ".state.pkl")
    start = {k: getattr(base, k) for k in settings.free}
    if resume and state_path.exists():
        try:
            state: TuneState = pickle.loads(state_path.read_bytes())
        except Exception as e:  # any unpickling failure: not a state this search wrote
            raise BipedError(f"{state_path} is not a tune-cpg resume state ({type(e).__name__}: "
                             f"{' '.join(str(e).split())[:200]}); delete it or pass "
                             "--no-resume") from None  # fmt: skip
        if not isinstance(state, TuneState):
            raise BipedError(f"{state_path} is not a tune-cpg resume state; delete it or pass "
                             "--no-resume")  # fmt: skip
        import dataclasses

        if dataclasses.replace(state.settings, generations=settings.generations) != settings:
            diff = differences(plain(dataclasses.asdict(state.settings), default=str),
                               plain(dataclasses.asdict(settings), default=str))  # fmt: skip
            raise BipedError(f"{state_path} was made with other settings ({diff}); rerun "
                             "with those, delete it or pass --no-resume")  # fmt: skip
        state.settings = settings  # more generations than before is allowed
        log(f"resuming at generation {state.generation} (best score {state.best_score:.4f})")
    else:
        d = len(settings.free)
        es = cma.CMAEvolutionStrategy(
            np.zeros(d), settings.sigma0,
            {"popsize": settings.popsize, "seed": settings.seed, "verbose": -9,
             "bounds": [-settings.bound, settings.bound]},
        )  # fmt: skip
        state = TuneState(settings, start, es)
        # the starting point itself is generation 0's reference
        s0, r0 = evaluate_population(base, settings, start, np.zeros((1, d)), body, options,
                                     nthread)  # fmt: skip
        state.best_x, state.best_score = [0.0] * d, float(s0[0])
        state.history.append({"generation": 0, "best": float(s0[0]), "rate": float(r0[0])})
        log(f"start: score {s0[0]:.4f}, success {100 * r0[0]:.1f} % of {len(settings.configs())}")
    while state.generation < settings.generations:
        t0 = time.time()
        xs = np.array(state.es.ask())
        scores, rates = evaluate_population(base, settings, start, xs, body, options, nthread)
        state.es.tell(list(xs), list(-scores))  # cma minimises
        i = int(np.argmax(scores))
        if scores[i] > state.best_score:
            state.best_score, state.best_x = float(scores[i]), xs[i].tolist()
        state.generation += 1
        state.history.append({"generation": state.generation, "best": float(scores[i]),
                              "rate": float(rates[i]), "mean": float(scores.mean()),
                              "seconds": round(time.time() - t0, 1)})  # fmt: skip
        atomic_write_bytes(state_path, pickle.dumps(state))
        log(f"generation {state.generation}/{settings.generations}: best {scores[i]:.4f} "
            f"(success {100 * rates[i]:.1f} %), mean {scores.mean():.4f}, overall best "
            f"{state.best_score:.4f}, {time.time() - t0:.0f} s")  # fmt: skip
    best = candidate_params(base, settings, start, np.array(state.best_x))
    record = {
        **provenance(),
        "method": f"CMA-ES (cma {cma.__version__}) in log space around the start values",
        "objective": f"success rate + {settings.survival_weight:.2f} x mean survival fraction "
        "on the sub-grid",
        "settings": plain(settings.__dict__),
        "start": start,
        "score": state.best_score,
        "history": state.history,
        "package_version": __version__,
    }
    best.save(out, record)
    return state
