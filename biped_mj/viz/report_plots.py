"""The report's figures (matplotlib, Agg): one style, labelled axes with units, byte-stable PNGs.

Every function takes plain data (lists, arrays, booleans) and writes one PNG atomically. The
PNGs carry no software or time stamp (``metadata={"Software": None}``), so the same data give
the same bytes: the report and its figures can be rebuilt and compared with ``git diff``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.files import atomic_path

#: one look for every report figure
STYLE: dict[str, Any] = {
    "figure.dpi": 100,
    "savefig.dpi": 100,
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 7,
    "legend.framealpha": 0.9,
}
COLOURS = {"cpg": "tab:gray", "torque": "tab:orange", "nn+pid": "tab:blue",
           "nn+nn": "tab:green"}  # fmt: skip
LABELS = {"cpg": "CPG", "torque": "torque NN", "nn+pid": "NN + PID", "nn+nn": "NN + NN"}


@contextlib.contextmanager
def _style() -> Iterator[Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from cycler import cycler

    rc = dict(STYLE)
    rc["axes.prop_cycle"] = cycler(color=["tab:orange", "tab:blue", "tab:green", "tab:red",
                                          "tab:purple", "tab:brown", "tab:gray"])
    with matplotlib.rc_context(rc):
        yield plt


def _save(fig: Any, plt: Any, path: str | Path) -> None:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", metadata={"Software": None})
    plt.close(fig)


def curves(series: Sequence[dict[str, Any]], path: str | Path, title: str, xlabel: str,
           ylabel: str, vlines: Sequence[tuple[float, str]] = (),
           note: str = "") -> None:  # fmt: skip
    """Lines: each series a dict with ``label``, ``x``, ``y`` and optional ``colour``,
    ``dashed`` (the paper's numbers are drawn dashed), ``marker``. ``vlines``: (x, label)."""
    with _style() as plt:
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for s in series:
            ax.plot(s["x"], s["y"], ls="--" if s.get("dashed") else "-",
                    marker=s.get("marker", "o"), ms=3.5, lw=1.3, color=s.get("colour"),
                    label=s["label"])  # fmt: skip
        for x, label in vlines:
            ax.axvline(x, color="k", lw=0.8, ls=":")
            ax.annotate(label, (x, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                        xytext=(3, -10), textcoords="offset points")  # fmt: skip
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        if note:
            ax.text(0.01, 0.02, note, transform=ax.transAxes, fontsize=7, va="bottom")
        ax.legend(loc="best")
        _save(fig, plt, path)


def outcome_maps(panels: Sequence[dict[str, Any]], path: str | Path, title: str) -> None:
    """Success maps of a controller against the CPG on the same configurations, one panel per
    grid: each panel a dict with ``title``, ``u0``, ``ramp_deg``, ``net`` and ``cpg`` (bools).
    Markers: walked by both, by the network only, by the CPG only, by neither."""
    with _style() as plt:
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.0), squeeze=False)
        for ax, p in zip(axes[0], panels, strict=True):
            u, r = np.asarray(p["u0"], float), np.asarray(p["ramp_deg"], float)
            a, b = np.asarray(p["net"], bool), np.asarray(p["cpg"], bool)
            for mask, kw, name in (
                (~a & ~b, dict(marker="x", c="0.7", s=8, linewidths=0.6), "neither"),
                (a & b, dict(marker="s", c="tab:green", s=9), "both"),
                (a & ~b, dict(marker="^", c="tab:blue", s=11), "network only"),
                (~a & b, dict(marker="v", c="tab:red", s=11), "CPG only"),
            ):
                ax.scatter(u[mask], r[mask], label=f"{name} ({int(mask.sum())})", **kw)
            ax.set_xlabel("speed excitation u0 (1)")
            ax.set_ylabel("ramp angle (deg, + uphill)")
            ax.set_title(p["title"], fontsize=9)
            ax.legend(loc="upper right", fontsize=6)
        fig.suptitle(title, fontsize=10)
        _save(fig, plt, path)


def error_maps(splits: dict[str, dict[str, Any]], path: str | Path, title: str) -> None:
    """Per-pattern approximation error over the configuration plane, one panel per data set:
    ``splits`` maps a split's name to its entry of a per-pattern MSE record (``patterns``,
    ``mean``, ``u0``, ``ramp_deg`` and ``mse``, scaled units; splits without patterns are
    left out), drawn on one logarithmic colour scale shared by the panels."""
    from matplotlib.colors import LogNorm

    panels = [(k, v) for k, v in splits.items() if v.get("patterns")]
    vals = np.concatenate([np.asarray(v["mse"], float) for _, v in panels]) if panels else []
    pos = vals[vals > 0] if len(vals) else vals
    norm = LogNorm(vmin=float(pos.min()), vmax=float(pos.max())) if len(pos) else None
    with _style() as plt:
        fig, axes = plt.subplots(1, max(len(panels), 1), figsize=(4.2 * len(panels) + 0.8, 4.0),
                                 squeeze=False, layout="constrained")  # fmt: skip
        sc = None
        for ax, (name, p) in zip(axes[0], panels, strict=False):
            sc = ax.scatter(np.asarray(p["u0"], float), np.asarray(p["ramp_deg"], float),
                            c=np.maximum(np.asarray(p["mse"], float), 1e-12), norm=norm,
                            cmap="viridis", marker="s", s=14)  # fmt: skip
            ax.set_xlabel("speed excitation u0 (1)")
            ax.set_ylabel("ramp angle (deg, + uphill)")
            ax.set_title(f"{name}: {p['patterns']} patterns, mean {p['mean']:.3g}", fontsize=9)
        if sc is not None:
            fig.colorbar(sc, ax=list(axes[0]), label="MSE per pattern (scaled, log)",
                         fraction=0.03, pad=0.01)  # fmt: skip
        fig.suptitle(title, fontsize=10)
        with atomic_path(path) as tmp:  # constrained layout: tight_layout cannot place the bar
            fig.savefig(tmp, format="png", metadata={"Software": None})
        plt.close(fig)


def grouped_bars(groups: Sequence[str], series: Sequence[dict[str, Any]], path: str | Path,
                 title: str, ylabel: str, xlabel: str = "") -> None:  # fmt: skip
    """Bars per group (x) and series; each series a dict with ``label``, ``values`` (NaN: no
    bar), optional ``colour`` and ``hatch`` (the paper's bars are hatched)."""
    with _style() as plt:
        fig, ax = plt.subplots(figsize=(8, 4.2))
        n = max(len(series), 1)
        width = 0.8 / n
        x = np.arange(len(groups))
        for i, s in enumerate(series):
            v = np.asarray(s["values"], float)
            ax.bar(x + (i - (n - 1) / 2) * width, np.nan_to_num(v, nan=0.0), width,
                   color=s.get("colour"), hatch=s.get("hatch"), edgecolor="k", lw=0.4,
                   alpha=0.55 if s.get("hatch") else 1.0, label=s["label"])  # fmt: skip
        ax.set_xticks(x, groups)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(loc="upper right", ncol=2)
        _save(fig, plt, path)


def unit_circle(points: Sequence[dict[str, Any]], path: str | Path, title: str) -> None:
    """Eigenvalues in the complex plane with the unit circle: each entry a dict with
    ``label``, ``re``, ``im`` (sequences) and optional ``colour``."""
    with _style() as plt:
        fig, ax = plt.subplots(figsize=(4.8, 4.6))
        t = np.linspace(0, 2 * np.pi, 361)
        ax.plot(np.cos(t), np.sin(t), "k", lw=0.8, label="unit circle")
        for p in points:
            ax.scatter(p["re"], p["im"], s=22, color=p.get("colour"), label=p["label"])
        ax.set_aspect("equal")
        ax.set_xlabel("real part (1)")
        ax.set_ylabel("imaginary part (1)")
        ax.set_title(title)
        ax.legend(loc="upper right")
        _save(fig, plt, path)


def phase_portraits(panels: Sequence[dict[str, Any]], path: str | Path, title: str) -> None:
    """Limit cycles, one panel per controller: each a dict with ``title``, ``x2`` (hip height,
    m), ``x1_dot`` and ``x2_dot`` (hip velocities, m/s)."""
    with _style() as plt:
        fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.6), squeeze=False)
        for ax, p in zip(axes[0], panels, strict=True):
            ax.plot(p["x2"], p["x2_dot"], lw=0.8, color="tab:blue", label="(x2, x2')")
            ax.plot(p["x2"], p["x1_dot"], lw=0.8, color="tab:orange", label="(x2, x1')")
            ax.set_xlabel("hip height x2 (m)")
            ax.set_ylabel("hip velocity (m/s)")
            ax.set_title(p["title"], fontsize=9)
            ax.legend(loc="upper right")
        fig.suptitle(title, fontsize=10)
        _save(fig, plt, path)
