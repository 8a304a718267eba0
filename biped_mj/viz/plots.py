"""Static plots of a rollout (matplotlib, Agg): the gait at a glance."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from biped_mj.files import atomic_path
from biped_mj.physics.geometry import feet_from_x
from biped_mj.physics.params import BodyParams


def gait_plot(traj: dict, path: str | Path, title: str = "") -> None:
    """Hip height, foot heights with stance bars, and the four limb angles against time.

    Alternating stance bars (right, left, right, ...) and foot heights that rise in swing are
    what walking looks like; hopping shows both feet leaving together, shuffling shows feet that
    never rise.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meta = json.loads(str(traj["meta"])) if "meta" in traj else {}
    body = BodyParams(**meta.get("body", {}))
    t, x, xd = traj["t"], traj["x"], traj["xd"]
    feet, _ = feet_from_x(x, xd, body)
    stance = traj["ground_force"][:, [1, 3]] > 0
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True, dpi=110)
    ax[0].plot(t, x[:, 1], "k")
    ax[0].set_ylabel("hip height (m)")
    for j, (name, c) in enumerate((("right", "tab:orange"), ("left", "tab:blue"))):
        ax[1].plot(t, feet[:, j, 1], c=c, label=f"{name} foot")
        on = np.where(stance[:, j], -0.02 - 0.015 * j, np.nan)
        ax[1].plot(t, on, c=c, lw=4)
    ax[1].set_ylabel("foot height (m)\n(bars: stance)")
    ax[1].legend(loc="upper right", fontsize=8)
    for i, c in zip(range(4), ("tab:orange", "tab:blue", "tab:red", "tab:cyan"), strict=True):
        ax[2].plot(t, np.rad2deg(x[:, [4, 7, 10, 13][i]]), c=c, label=f"theta{i + 1}")
    ax[2].set_ylabel("limb angle (deg)")
    ax[2].set_xlabel("time (s)")
    ax[2].legend(loc="upper right", fontsize=8, ncol=4)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title or f"u0 = {meta.get('u0')}, ramp {meta.get('ramp_deg')} deg")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def limit_cycles_plot(cycles: dict[str, dict], path: str | Path, title: str = "") -> None:
    """Fig. 15: per controller, the hip's limit cycle as (x2, x2') (blue) and (x2, x1')
    (orange); ``cycles`` maps a label to arrays ``x2`` (m), ``x1_dot``, ``x2_dot`` (m/s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(cycles))
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.8 * rows), squeeze=False)
    for ax, (label, c) in zip(axes.flat, cycles.items(), strict=False):
        x2 = np.asarray(c["x2"])
        ax.plot(x2, np.asarray(c["x2_dot"]), color="tab:blue", lw=0.8, label="(x2, x2')")
        ax.plot(x2, np.asarray(c["x1_dot"]), color="tab:orange", lw=0.8, label="(x2, x1')")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x2 (hip height, m)")
        ax.set_ylabel("x2', x1' (m/s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(cycles):]:
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def lines_with_spread(series: dict[str, list[tuple[float, float, float]]], path: str | Path,
                      xlabel: str, ylabel: str, title: str = "") -> None:
    """One line per series of (x, y, spread) points, the spread as error bars; PNG, atomic.

    Series whose names share their first word (a controller) share a colour; the last word
    (a grid) picks the line style.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    heads = sorted({k.split()[0] for k in series})
    tails = sorted({k.split()[-1] for k in series})
    styles = ["-", "--", ":", "-."]
    for name in sorted(series):
        pts = sorted(series[name])
        x, y, e = (np.array(v, dtype=float) for v in zip(*pts, strict=True))
        ax.errorbar(x, y, yerr=e, capsize=3, marker="o", ms=3,
                    color=f"C{heads.index(name.split()[0])}",
                    ls=styles[tails.index(name.split()[-1]) % len(styles)], label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
