"""How a measured success rate is judged against the paper's: the tolerance and the statuses.

A success rate is *reproduced* when it lies within :func:`tolerance_pts` of the paper's cell
(``max(3 points, 2 binomial standard errors of our rate)``); :func:`compare_cells` pairs each
of the paper's cells with our best matching measurement and :func:`numeric_status` turns a
list of pairs into a table's status.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from biped_mj.reporting import paper
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import NAMES, Measured, best, close, fmt_cond, matches

#: the smallest tolerance, in percentage points
TOL_PTS = 3.0
#: the number of binomial standard errors of our rate that the tolerance covers at least
TOL_SE = 2.0


def tolerance_pts(pct: float, n: int | None) -> float:
    """The reproduction tolerance (points) of a rate of ``pct`` % on ``n`` configurations.

    3 points is about twice the binomial standard error of a rate near 30 % on a full grid
    (1.3 points at n = 1240), and as large as the step-size noise of the verdicts measured in
    ``docs/results/fast_mode.md`` (the exact mode at dt/2 flips up to 2.5 % of them); a
    sub-grid of 225 configurations is a smaller sample, so its tolerance grows to two of its
    standard errors (5.3 points at 20 %).
    """
    if not n:
        return TOL_PTS
    p = min(max(pct / 100.0, 0.0), 1.0)
    return max(TOL_PTS, TOL_SE * 100.0 * math.sqrt(p * (1 - p) / n))


@dataclass
class Compared:
    """One of the paper's cells with our measurement of it (None: not run)."""

    cell: paper.Cell
    ours: Measured | None

    @property
    def delta(self) -> float | None:
        return None if self.ours is None else self.ours.pct - self.cell.pct

    @property
    def tol(self) -> float | None:
        return None if self.ours is None else tolerance_pts(self.ours.pct, self.ours.configs)

    @property
    def within(self) -> bool | None:
        return None if self.ours is None else abs(self.delta) <= self.tol + 1e-9


def compare_cells(cells: tuple[paper.Cell, ...], ms: list[Measured],
                  ignore: tuple[str, ...] = (),
                  prefer: Callable[[Measured], bool] | None = None) -> list[Compared]:  # fmt: skip
    """Each paper cell with our best matching measurement (``ignore``: conditions not to
    match, e.g. ("l2", "M") for a selected controller whose (L2, M) differs from the
    paper's; ``prefer``: where several variants match a cell, judge one of these if there
    is one)."""
    out = []
    for c in cells:
        hits = [m for m in ms if matches(c, m, ignore)]
        liked = [m for m in hits if prefer(m)] if prefer is not None else []
        out.append(Compared(c, best(liked or hits)))
    return out


def numeric_status(cmp: list[Compared]) -> tuple[str, str]:
    """(status, detail) of a list of compared cells."""
    run = [c for c in cmp if c.ours is not None]
    if not run:
        return "not run", f"none of the paper's {len(cmp)} cells run"
    out = [c for c in run if not c.within]
    part = "" if len(run) == len(cmp) else f"; {len(run)} of {len(cmp)} cells run"
    if not out:
        worst = max(run, key=lambda c: abs(c.delta))
        return "reproduced", (f"{len(run)} cells within tolerance (largest {worst.delta:+.2f} "
                              f"pts){part}")  # fmt: skip
    worst = max(out, key=lambda c: abs(c.delta))
    return "differs", (f"{len(out)} of {len(run)} cells outside tolerance; largest "
                       f"{worst.delta:+.2f} pts ({cell_name(worst.cell)}: "
                       f"{worst.ours.pct:.2f} vs {worst.cell.pct:g} %){part}")  # fmt: skip


def cell_name(c: paper.Cell) -> str:
    cond = fmt_cond(dict(c.condition))
    return f"{NAMES.get(c.controller, c.controller)} {c.split}" + (f", {cond}" if cond else "")


def paper_cpg(c: paper.Cell) -> float | None:
    """The paper's CPG on the same split and condition (its tables' CPG column)."""
    for cc in paper.ITEMS[c.item].cells if c.item in paper.ITEMS else ():
        if cc.controller == "cpg" and cc.split == c.split and all(
                k not in dict(c.condition) or close(dict(c.condition)[k], v)
                for k, v in cc.condition):  # fmt: skip
            return cc.pct
    return dict(zip(SPLITS, (x.pct for x in paper.TABLE2), strict=True)).get(c.split)
