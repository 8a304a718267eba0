"""How a measured success rate is judged against the paper's: the tolerance and the statuses.

A success rate is *reproduced* when it lies within :func:`tolerance_pts` of the paper's cell
(``max(3 points, 2 binomial standard errors of our rate)``). Outside it, a network *exceeds*
or falls *short* of the paper's, and the CPG *differs* (:attr:`Compared.verdict`).
:func:`compare_cells` pairs each of the paper's cells with our best matching measurement and
:func:`numeric_status` turns a list of pairs into a table's status; a table judged by the
paper's statements gets *holds* / *does not hold* per statement
(:func:`biped_mj.reporting.claims.claims_status`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from biped_mj.reporting import paper
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import NAMES, Measured, best, close, fmt_cond, matches

#: a cell's verdicts: within the tolerance; a network above / below the paper's; the CPG outside
REPRODUCED, EXCEEDS, SHORT, DIFFERS = "reproduced", "exceeds", "short", "differs"
CELL_VERDICTS = (REPRODUCED, EXCEEDS, SHORT, DIFFERS)
#: a statement's verdicts (tables whose body the paper's text lost are judged by them)
HOLDS, DOES_NOT_HOLD = "holds", "does not hold"
#: an item with no result file, or whose rows lack what a comparison needs
NOT_RUN, NOT_COMPARED = "not run", "not compared"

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

    @property
    def verdict(self) -> str | None:
        """:data:`REPRODUCED` within the tolerance; outside it :data:`EXCEEDS` or :data:`SHORT`
        for a network (above or below the paper's) and :data:`DIFFERS` for the CPG, whose
        success is a property of the model, not a result to beat; None when not run."""
        if self.ours is None:
            return None
        if self.within:
            return REPRODUCED
        if self.cell.controller == "cpg":
            return DIFFERS
        return EXCEEDS if self.delta > 0 else SHORT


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
    """(status, detail) of a list of compared cells: the verdicts present, in
    :data:`CELL_VERDICTS` order (e.g. "exceeds, short"), and the largest difference of each."""
    run = [c for c in cmp if c.ours is not None]
    if not run:
        return NOT_RUN, f"none of the paper's {len(cmp)} cells run"
    part = "" if len(run) == len(cmp) else f"; {len(run)} of {len(cmp)} cells run"
    by = {v: [c for c in run if c.verdict == v] for v in CELL_VERDICTS}
    if not any(by[v] for v in CELL_VERDICTS if v != REPRODUCED):
        worst = max(run, key=lambda c: abs(c.delta))
        return REPRODUCED, (f"{len(run)} cells within tolerance (largest {worst.delta:+.2f} "
                            f"pts){part}")  # fmt: skip
    status = ", ".join(v for v in CELL_VERDICTS if by[v] and v != REPRODUCED)
    details = []
    for v in CELL_VERDICTS:
        if by[v] and v != REPRODUCED:
            worst = max(by[v], key=lambda c: abs(c.delta))
            details.append(f"{len(by[v])} {v} (largest {worst.delta:+.2f} pts, "
                           f"{cell_name(worst.cell)}: {worst.ours.pct:.2f} vs "
                           f"{worst.cell.pct:g} %)")  # fmt: skip
    if by[REPRODUCED]:
        details.append(f"{len(by[REPRODUCED])} within tolerance")
    return status, f"of {len(run)} cells: " + "; ".join(details) + part


def counts(cmp: list[Compared]) -> dict[str, int]:
    """How many cells have each verdict."""
    return {v: sum(c.verdict == v for c in cmp) for v in CELL_VERDICTS}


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
