"""The experiments' figures (matplotlib, Agg): success maps and selection curves.

Plain data in, one PNG out, written atomically: the grid's success map (the paper's Fig. 11),
a pipeline against the CPG on the same configurations (Figs. 11 and 14) and a checkpoint
selection's success against the epoch (Figs. 9 and 13).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.files import atomic_path


def success_map(rows: list[dict[str, Any]], path: str | Path, title: str = "") -> None:
    """The success map as the paper's Fig. 11: u0 x ramp, walked (filled) or failed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    u = np.array([r["u0"] for r in rows])
    ramp = np.array([r["ramp_deg"] for r in rows])
    ok = np.array([bool(r["success"]) for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    ax.scatter(u[~ok], ramp[~ok], s=14, marker="x", c="0.6", linewidths=0.8, label="fails")
    ax.scatter(u[ok], ramp[ok], s=16, marker="s", c="tab:green", label="walks")
    ax.set_xlabel("speed excitation u0")
    ax.set_ylabel("ramp angle (deg, + uphill)")
    rate = 100 * ok.mean() if len(ok) else float("nan")
    ax.set_title(f"{title}  {ok.sum()}/{len(ok)} walk ({rate:.2f} %)".strip())
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=Path(path).suffix[1:] or "png")
    plt.close(fig)


def comparison_map(u0: Sequence[float], ramp_deg: Sequence[float], net: Sequence[bool],
                   cpg: Sequence[bool], path: str | Path, title: str = "") -> None:
    """Success map of a pipeline against the CPG on the same configurations (the paper's
    Figs. 11, 14), atomically: ``net`` and ``cpg`` are the two verdicts at each (u0, ramp).

    Markers: walked by both, by the network only, by the CPG only, by neither.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    u = np.asarray(u0, dtype=float)
    ramp = np.asarray(ramp_deg, dtype=float)
    a = np.asarray(net, dtype=bool)
    b = np.asarray(cpg, dtype=bool)
    n = len(a)
    rate = a.sum() / n if n else math.nan
    cpg_rate = b.sum() / n if n else math.nan
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for mask, style, name in (
        (~a & ~b, dict(marker="x", c="0.7", s=12, linewidths=0.7), "neither"),
        (a & b, dict(marker="s", c="tab:green", s=16), "both"),
        (a & ~b, dict(marker="^", c="tab:blue", s=20), "network only"),
        (~a & b, dict(marker="v", c="tab:red", s=20), "CPG only"),
    ):
        ax.scatter(u[mask], ramp[mask], label=f"{name} ({int(mask.sum())})", **style)
    ax.set_xlabel("speed excitation u0")
    ax.set_ylabel("ramp angle (deg, + uphill)")
    ax.set_title(f"{title}\nnetwork {int(a.sum())}/{n} ({100 * rate:.2f} %), "
                 f"CPG {int(b.sum())}/{n} ({100 * cpg_rate:.2f} %)".strip(),
                 fontsize=10)  # fmt: skip
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def selection_plot(path: Path, rows, labels, final_labels, best_epoch, title: str) -> None:
    """Success rate (%) vs epoch per selection set (the paper's Fig. 9), atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [r["epoch"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for lb in labels:
        ax.plot(epochs, [100 * r[f"{lb}_rate"] for r in rows], marker="o", ms=3, label=lb)
    best = next(r for r in rows if r["epoch"] == best_epoch)
    for lb in final_labels:
        if lb not in labels and f"{lb}_rate" in best:
            ax.plot([best_epoch], [100 * best[f"{lb}_rate"]], marker="*", ms=10, ls="none",
                    label=f"{lb} (selected)")  # fmt: skip
    ax.axvline(best_epoch, color="0.5", ls="--", lw=0.8, label=f"selected: epoch {best_epoch}")
    ax.set_xlabel("epoch")
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-2, 102)
    # the loss beside the walks (Fig. 9): a smaller loss is not a better closed-loop controller;
    # the val loss where the data set has a val split, the training loss always
    curves = [(k, [r.get(k) for r in rows]) for k in ("val_loss", "train_loss")]
    curves = [(k, v) for k, v in curves if any(x is not None for x in v)]
    if curves:
        ax2 = ax.twinx()
        for (k, vals), ls in zip(curves, (":", "-.")[: len(curves)], strict=True):
            ax2.plot(epochs, [math.nan if v is None else v for v in vals], color="0.5", lw=0.9,
                     ls=ls, label=k.replace("_", " "))  # fmt: skip
        ax2.set_ylabel("loss (eq. 15)", color="0.4")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax2.legend(h1 + h2, l1 + l2, loc="best", fontsize=8, framealpha=0.9)
    else:
        ax.legend(loc="best", fontsize=8, framealpha=0.9)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def rl_curve(path: str | Path, curves: dict[str, tuple[Sequence[float], Sequence[float]]],
             levels: dict[str, float], n: int, grid: str = "sub4_val",
             marks: dict[str, float] | None = None) -> None:  # fmt: skip
    """The RL learning curves: walks on ``grid`` (of ``n`` configurations) against
    environment steps, one line per variant (``curves``: name -> (env-steps, walks)), the
    other controllers' walks on the same grid drawn across (``levels``: name -> walks), and
    each variant's selected checkpoint marked (``marks``: name -> env-steps)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=120)
    colors = {}
    for name, (steps, walks) in curves.items():
        (line,) = ax.plot(np.asarray(steps) / 1e6, walks, marker="o", ms=3, lw=1.6, label=name)
        colors[name] = line.get_color()
        if marks and name in marks:
            i = int(np.argmin(np.abs(np.asarray(steps) - marks[name])))
            ax.plot([steps[i] / 1e6], [walks[i]], marker="*", ms=13, c=line.get_color(),
                    mec="k", zorder=5)
    styles = ["--", ":", "-.", (0, (5, 1)), (0, (1, 1))]
    for i, (name, w) in enumerate(levels.items()):
        ax.axhline(w, ls=styles[i % len(styles)], c="0.35", lw=1.1)
        ax.annotate(f"{name} {w:g}", (1.0, w), xycoords=("axes fraction", "data"),
                    xytext=(-4, 2), textcoords="offset points", ha="right", fontsize=8,
                    color="0.25")
    ax.set_xlabel("environment steps (millions; 10 ms each)")
    ax.set_ylabel(f"walks on {grid} (of {n})")
    ax.set_ylim(-1, n + 2)
    ax.set_title(f"PPO learning curves: walks of the deterministic policy on {grid}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
