"""The paper's numbers and claims, as data: Çatalbaş & Morgül, Tables 2-13 and Figs. 9-15.

Every number here was copied from the paper's text (``shared/seed/000_052e341013531916.txt``),
with the table or figure it comes from and its page. **Pages** are PDF pages counted from 1:
the text marks pages with anchors ``#page-N-0`` that count from 0, so an anchor ``page-8-0``
next to a table's reference is written here as page 9. Where the text has no anchor for a
table (Tables 12 and 13), ``page`` is None and ``where`` names the section instead.

The extracted text lost the bodies of Tables 3, 4, 9, 11, 12 and 13 (only their captions and
the discussion around them survive); for those the paper's statements about them are kept as
:class:`Claim` texts, with the section they come from, and the report checks our results
against the statements instead of numbers. Nothing here is estimated or read off a figure.

Conditions of a cell: ``l2`` (L2 regularisation constant), ``M`` (mini-batch size),
``roughness`` (terrain multiplier), ``mass_scale``, ``torque_limit`` (fraction of the CPG's
largest training torque). Controllers: ``cpg``, ``torque`` (NN, Fig. 6), ``nn+pid``
(position network with the PID, Fig. 7), ``nn+nn`` (position network with the PID-replacement
network, Fig. 8).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from biped_mj.errors import BipedError

SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class Cell:
    """One success rate (%) of the paper."""

    item: str  #: "Table 5"
    page: int | None
    controller: str
    split: str
    pct: float
    condition: tuple[tuple[str, float], ...] = ()

    def cond(self) -> dict[str, float]:
        return dict(self.condition)


@dataclass(frozen=True)
class Claim:
    """A statement of the paper about a table whose body the text lost (or about a figure)."""

    key: str  #: the name of its check in :data:`biped_mj.reporting.claims.CLAIMS`
    text: str
    where: str  #: section / page


@dataclass(frozen=True)
class Item:
    """A table or figure of the paper: what it shows, where, and its numbers or claims."""

    item: str
    title: str
    page: int | None
    where: str
    cells: tuple[Cell, ...] = ()
    claims: tuple[Claim, ...] = ()
    facts: dict[str, Any] = field(default_factory=dict)  #: other numbers from the text


def _cells(item: str, page: int | None, controller: str, values: tuple[float, float, float],
           **cond: float) -> tuple[Cell, ...]:  # fmt: skip
    c = tuple(sorted(cond.items()))
    return tuple(Cell(item, page, controller, s, v, c) for s, v in zip(SPLITS, values,
                                                                       strict=True))


# ---------------------------------------------------------------------------- Table 2 (p. 9)
TABLE2 = _cells("Table 2", 9, "cpg", (32.1, 21.67, 15.91))
#: Table 2's counts: walks / configurations
TABLE2_COUNTS = {"train": (398, 1240), "val": (195, 900), "test": (148, 930)}

# ---------------------------------------------------------------------------- Table 5 (p. 15)
#: Table 5 by cell: (L2, M) -> (train, val, test) %; cells missing here are not in the paper
TABLE5_VALUES = {
    (0.0, 1): (29.03, 24.44, 11.51), (0.0, 40): (27.9, 14.11, 10.32),
    (0.0, 199): (30.4, 18.44, 9.68), (0.0005, 1): (28.06, 19.44, 12.04),
    (0.005, 1): (28.55, 28.11, 17.96), (0.005, 40): (30.73, 18.56, 15.16),
    (0.005, 199): (24.44, 17.67, 11.29), (0.05, 1): (14.76, 35.0, 24.41),
    (0.05, 40): (35.65, 13.44, 15.81), (0.05, 199): (48.47, 22.33, 23.66),
    (0.5, 1): (4.19, 10.89, 2.69), (0.5, 40): (44.35, 30.44, 25.91),
    (0.5, 199): (53.06, 31.22, 33.55),
}  # fmt: skip
TABLE5 = tuple(c for (l2, m), v in TABLE5_VALUES.items() for c in _cells("Table 5", 15, "torque", v,
                                                                 l2=l2, M=m))

# ---------------------------------------------------------------------------- Table 7 (p. 19)
#: Table 7 by cell: (L2, M) -> (train, val, test) %
TABLE7_VALUES = {
    (0.0, 40): (59.76, 46.0, 41.61), (0.0, 199): (49.03, 45.56, 34.84),
    (0.005, 40): (62.1, 53.0, 37.96), (0.005, 199): (53.15, 44.56, 40.75),
    (0.05, 40): (68.87, 56.22, 38.39), (0.05, 199): (71.69, 64.67, 55.16),
    (0.5, 40): (39.35, 22.67, 14.62), (0.5, 199): (69.84, 39.56, 31.08),
}  # fmt: skip
TABLE7 = tuple(c for (l2, m), v in TABLE7_VALUES.items() for c in _cells("Table 7", 19, "nn+pid", v,
                                                                 l2=l2, M=m))

# ------------------------------------------------------------------ Tables 6 and 8 (pp. 19, 22)
ROUGHNESS = (0.0, 0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04)
#: roughness -> (train, val, test) %, CPG (the same in Tables 6 and 8)
_CPG_ROUGH = (
    (32.1, 21.67, 15.91), (34.92, 22.56, 17.1), (34.84, 23.22, 17.42), (30.4, 21.33, 15.38),
    (17.42, 11.67, 8.17), (6.37, 4.44, 3.23), (2.58, 1.22, 1.4), (0.08, 0.0, 0.0),
    (0.0, 0.0, 0.0),
)  # fmt: skip
_T6_NN = (
    (53.06, 31.22, 33.55), (54.68, 30.78, 31.61), (53.31, 29.78, 31.29), (48.47, 25.44, 25.81),
    (32.58, 16.67, 17.31), (14.6, 8.44, 8.71), (6.85, 2.56, 4.95), (0.16, 0.0, 0.43),
    (0.0, 0.0, 0.0),
)  # fmt: skip
_T8_PID = (
    (71.69, 64.67, 55.16), (71.94, 64.33, 54.84), (71.53, 64.0, 54.52), (69.44, 61.78, 54.19),
    (62.98, 57.78, 49.78), (56.05, 52.0, 41.94), (49.6, 41.11, 35.91), (25.24, 22.0, 11.61),
    (0.0, 0.0, 0.0),
)  # fmt: skip
TABLE8_NN_VALUES = (
    (75.4, 68.0, 55.48), (75.4, 67.89, 55.38), (74.76, 67.33, 54.09), (73.06, 65.78, 52.26),
    (67.26, 58.89, 47.1), (58.06, 48.11, 40.0), (44.35, 37.89, 31.94), (23.31, 19.67, 17.2),
    (0.0, 0.0, 0.0),
)  # fmt: skip
TABLE6 = tuple(
    c for r, cpg, nn in zip(ROUGHNESS, _CPG_ROUGH, _T6_NN, strict=True)
    for c in _cells("Table 6", 19, "cpg", cpg, roughness=r) + _cells("Table 6", 19, "torque",
                                                                      nn, roughness=r)
)  # fmt: skip
TABLE8 = tuple(
    c for r, cpg, pid, nn in zip(ROUGHNESS, _CPG_ROUGH, _T8_PID, TABLE8_NN_VALUES, strict=True)
    for c in (_cells("Table 8", 22, "cpg", cpg, roughness=r)
              + _cells("Table 8", 22, "nn+pid", pid, roughness=r)
              + _cells("Table 8", 22, "nn+nn", nn, roughness=r))
)  # fmt: skip

# --------------------------------------------------------------------------- Table 10 (p. 23)
#: 25 % of the CPG's largest joint torque in the training-set generation (sec. 4.5)
TORQUE_LIMIT = 0.25
TABLE10 = (
    _cells("Table 10", 23, "cpg", (26.77, 18.78, 15.59))
    + _cells("Table 10", 23, "torque", (27.5, 13.0, 7.74), l2=0.0)
    + _cells("Table 10", 23, "torque", (27.18, 21.67, 21.29), l2=0.005)
    + _cells("Table 10", 23, "torque", (37.58, 22.11, 26.67), l2=0.05)
    + _cells("Table 10", 23, "torque", (6.13, 3.78, 2.04), l2=0.5)
    + _cells("Table 10", 23, "nn+pid", (92.26, 83.11, 68.39), l2=0.05)
    + _cells("Table 10", 23, "nn+nn", (51.94, 49.22, 40.54), l2=0.0)
)

ITEMS: dict[str, Item] = {
    "Table 2": Item("Table 2", "CPG success on the three grids (data-set generation)", 9,
                    "sec. 3.1", TABLE2, facts={"counts": TABLE2_COUNTS}),
    "Table 3": Item("Table 3", "torque-network architectures (Configurations #1-#5)", 11,
                    "sec. 3.2.1", claims=(
        Claim("t3_c1_best_test", "Configuration #1 (one LSTM layer of 50 + regression 6) has "
              "the highest testing-set walking success", "sec. 3.2.1"),
        Claim("t3_c1_worst_test_mse", "Configuration #1 has the highest testing-set "
              "approximation error", "sec. 3.2.1"),
    )),  # fmt: skip
    "Table 4": Item("Table 4", "PID-replacement architectures (LSTM vs fully feed-forward)", 14,
                    "secs. 3.4 and 4.7", claims=(
        Claim("t4_lstm_lowest_error", "the lowest error is obtained with L2 = 0 and the 50-neuron "
              "LSTM layer", "sec. 3.4"),
        Claim("t4_lstm_walks_most", "fully feed-forward networks (3 and 5 layers) do not walk "
              "as much as the LSTM network", "sec. 4.7"),
    )),  # fmt: skip
    "Table 5": Item("Table 5", "torque network: success per (L2, M), selected by validation",
                    15, "sec. 4.1", TABLE5),
    "Table 6": Item("Table 6", "rough terrain, torque network vs CPG", 19, "sec. 4.1", TABLE6),
    "Table 7": Item("Table 7", "position network (NN + PID): success per (L2, M)", 19,
                    "sec. 4.2", TABLE7),
    "Table 8": Item("Table 8", "rough terrain, NN + PID and NN + NN vs CPG", 22, "sec. 4.3",
                    TABLE8),
    "Table 9": Item("Table 9", "robot weight increase", 22, "sec. 4.4", claims=(
        Claim("t9_nn_beat_cpg", "for each weight level the selected NNBCs walk more than the "
              "CPG on every data set", "sec. 4.4"),
        Claim("t9_nnnn_best_train_val", "NN + NN reaches the highest training and validation "
              "success", "sec. 4.4"),
        Claim("t9_nnpid_best_test", "NN + PID reaches the highest testing success",
              "sec. 4.4"),
        Claim("t9_torque_below_position", "the torque network walks less than the position "
              "controllers", "sec. 4.4"),
    )),  # fmt: skip
    "Table 10": Item("Table 10", "joint torques limited to 25 % of the CPG's largest", 23,
                     "sec. 4.5", TABLE10, facts={"torque_limit": TORQUE_LIMIT,
                                                 "pid_gains_limited": (4500, 0, 600)}),
    "Table 11": Item("Table 11", "COG and ZMP criteria: share of walking time satisfied", 23,
                     "sec. 4.6", claims=(
        Claim("t11_cog_nn_below_cpg", "the NNBCs satisfy the COG criterion for a lower share "
              "of time than the CPG", "sec. 4.6"),
        Claim("t11_cog_position_below_torque", "the position controllers satisfy COG slightly "
              "less than the torque network", "sec. 4.6"),
        Claim("t11_zmp_below_cog", "the ZMP criterion is satisfied for slightly shorter "
              "durations than COG", "sec. 4.6"),
        Claim("t11_zmp_torque_highest", "the highest ZMP shares are the torque network's, the "
              "lowest the position controllers'", "sec. 4.6"),
    )),  # fmt: skip
    "Table 12": Item("Table 12", "limit-cycle (Poincaré) eigenvalues at u0 = 6.41, ramp 0",
                     None, "sec. 4.6 (table without a page anchor; next to Fig. 15, p. 24)",
                     claims=(
        Claim("t12_inside_unit_circle", "all eigenvalues lie inside the unit circle",
              "sec. 4.6"),
        Claim("t12_cpg_smallest", "the CPG has the eigenvalues of lowest modulus", "sec. 4.6"),
        Claim("t12_torque_largest", "among the NNBCs the torque network has the largest "
              "modulus", "sec. 4.6"),
    ), facts={"u0": 6.41, "ramp_deg": 0.0}),  # fmt: skip
    "Table 13": Item("Table 13", "retuned (wider) CPG and networks trained on its data",
                     None, "sec. 4.7, Remark 2 (table without a page anchor)", claims=(
        Claim("t13_nn_beat_wide_cpg", "torque, position and PID-replacement networks trained "
              "on the retuned CPG's data all walk more than that CPG", "Remark 2"),
        Claim("t13_wide_beats_taga", "the retuned CPG walks more than the original",
              "Remark 2"),
    ), facts={"ramp_range_before": (-6.53, 6.53), "ramp_range_after": (-8.18, 9.55),
              "ramp_range_increase_pct": 35.8}),  # fmt: skip
    "Remark 1": Item("Remark 1", "dropout 0.1 and 0.2 after the LSTM layer", None,
                     "sec. 4.7, Remark 1", claims=(
        Claim("r1_torque_no_gain", "dropout does not increase the torque network's success",
              "Remark 1"),
        Claim("r1_position_some_gain", "for the position controller some improvement is "
              "observed in certain cases", "Remark 1"),
    ), facts={"dropout": (0.1, 0.2)}),  # fmt: skip
    "Fig. 9": Item("Fig. 9", "torque network: walking success during training", 15,
                   "sec. 4.1", TABLE5[-3:], facts={"selected_epoch": 4000, "l2": 0.5, "M": 199}),
    "Fig. 10": Item("Fig. 10", "torque MSE between CPG and selected network, per pattern", 16,
                    "sec. 4.1", claims=(
        Claim("f10_outer_boundary", "the torque difference between the CPG and the selected "
              "controller increases for patterns at the outer boundaries of the data sets",
              "sec. 4.1"),
    )),  # fmt: skip
    "Fig. 11": Item("Fig. 11", "success map: selected torque network vs CPG", 18, "sec. 4.1",
                    TABLE5[-3:]),
    "Fig. 12": Item("Fig. 12", "success vs roughness multiplier, torque network and CPG", 19,
                    "sec. 4.1", TABLE6),
    "Fig. 13": Item("Fig. 13", "position network: walking success during training", 20,
                    "sec. 4.2", tuple(c for c in TABLE7 if c.cond() == {"l2": 0.05, "M": 199}),
                    facts={"selected_epoch": 37500, "l2": 0.05, "M": 199}),
    "Fig. 14": Item("Fig. 14", "success map: selected position network (NN + PID) vs CPG", 21,
                    "sec. 4.2", tuple(c for c in TABLE7 if c.cond() == {"l2": 0.05, "M": 199})),
    "Fig. 15": Item("Fig. 15", "limit-cycle trajectories of the hip states, u0 = 6.41, ramp 0",
                    24, "sec. 4.6", facts={"u0": 6.41, "ramp_deg": 0.0}),
}

#: the report's order
ORDER = tuple(ITEMS)

#: the selected controllers of the paper (the headline table): controller -> (item, condition)
SELECTED = {
    "cpg": ("Table 2", {}),
    "torque": ("Table 5", {"l2": 0.5, "M": 199}),
    "nn+pid": ("Table 7", {"l2": 0.05, "M": 199}),
    "nn+nn": ("Table 8", {"roughness": 0.0}),
}


def cells(item: str) -> tuple[Cell, ...]:
    """The paper's cells of a table or figure (empty where the text has no numbers)."""
    return ITEMS[item].cells


def selected_pct(controller: str, split: str) -> tuple[float, Cell]:
    """The paper's success (%) of its selected controller on a split, and the cell."""
    item, cond = SELECTED[controller]
    for c in ITEMS[item].cells:
        if c.controller == controller and c.split == split and c.cond() == cond:
            return c.pct, c
    raise KeyError((controller, split))


def cpg_pct(split: str) -> float:
    """The paper's CPG success (%) on a split (Table 2)."""
    return next(c.pct for c in TABLE2 if c.split == split)


def paper_cell(pipeline: str, l2: float | None, m: int | None) -> tuple[float, ...] | None:
    """The paper's (train, val, test) % of a pipeline's (L2, M) cell (Tables 5 and 7; NN + NN:
    Table 8 at roughness 0, the paper's only NN + NN setting), or None."""
    if pipeline == "torque" and l2 is not None:
        return TABLE5_VALUES.get((float(l2), int(m or 0)))
    if pipeline == "nn+pid" and l2 is not None:
        return TABLE7_VALUES.get((float(l2), int(m or 0)))
    if pipeline == "nn+nn":
        return TABLE8_NN_VALUES[0]
    return None


# ------------------------------------------------------------ the robustness summaries' form
#: the robustness tables' summary names (``biped-mj robustness --table``) and paper items
ROBUSTNESS_ITEMS = {"6_8": ("Table 6", "Table 8"), "9": ("Table 9",), "10": ("Table 10",)}


def paper_numbers(table: str) -> dict[str, Any]:
    """The paper's numbers for a robustness table's summary: controller -> grid -> level ->
    success % (full grids), with ``page``; Table 10's columns are keyed as the robustness
    experiment's controllers (``torque_l2-<L2>`` for the retrained torque networks,
    ``nn+pid_limit``, ``nn+nn_limit``) with level ``limit``; Table 9 (whose numbers the text
    lost) carries the paper's claims instead."""
    if table not in ROBUSTNESS_ITEMS:
        raise BipedError(f"unknown robustness table {table!r} (known: "
                         f"{', '.join(ROBUSTNESS_ITEMS)})")
    items = ROBUSTNESS_ITEMS[table]
    out: dict[str, Any] = {}
    if table == "6_8":
        for item in items:
            for c in cells(item):
                lv = f"{c.cond()['roughness']:g}"
                out.setdefault(c.controller, {}).setdefault(c.split, {})[lv] = c.pct
    elif table == "10":
        names = {"cpg": "cpg", "nn+pid": "nn+pid_limit", "nn+nn": "nn+nn_limit"}
        for c in cells("Table 10"):
            name = names.get(c.controller) or f"torque_l2-{c.cond()['l2']:g}"
            out.setdefault(name, {}).setdefault(c.split, {})["limit"] = c.pct
        out["pid_gains_limited"] = list(ITEMS["Table 10"].facts["pid_gains_limited"])
    else:
        out["claims"] = {cl.key: cl.text for cl in ITEMS["Table 9"].claims}
        out["note"] = "the text lost the body of Table 9 (its levels and numbers)"
    out["page"] = "; ".join(f"{i} (p. {ITEMS[i].page}, {ITEMS[i].where})" for i in items)
    return out


# ------------------------------------------------ Tables 11 and 12, as their summaries quote them
#: what the paper says of Table 11 (sec. 4.6), as ``biped-mj stability-table --table 11`` quotes
#: it in its JSON and Markdown (the checks of the report are the Item's claims)
TABLE11_TEXT = {
    "numbers": "not in the text we have (the table's body is lost in the extraction)",
    "statements": [
        "the NNBCs satisfy the COG criterion for a lower share of the walking time than the CPG",
        "the position controllers slightly less than the torque controller",
        "the ZMP criterion holds for slightly shorter durations than COG: the stance ground "
        "forces fluctuate with high amplitude, which puts noise in the second derivatives of "
        "the state used for the ZMP; the ZMP oscillates back and forth about the support "
        "polygon without leaving it permanently",
        "highest ZMP shares for the torque controller, lowest for the position controllers",
        "support polygon redefined as the interval between the feet's horizontal "
        "projections, independently of contact; only successful walks analysed",
    ],
}

#: what the paper says of Table 12 (sec. 4.6), as ``biped-mj stability-table --table 12`` quotes it
TABLE12_TEXT = {
    "numbers": "not in the text we have (the table's body is lost in the extraction)",
    "case": "ramp 0 deg, u0 = 6.41, 'all controllers acquire successful locomotion' there",
    "statements": [
        "all eigenvalues inside the unit circle (locally stable limit cycles)",
        "the CPG has the eigenvalues of lowest amplitude (fastest recovery)",
        "among the NNBCs the torque controller has the highest eigenvalue amplitude",
    ],
    "section": "h = [x2, x1', x2'] at the apex: right thigh in front of the hip, hip at its "
    "highest point in the step (eq. 27); D of eq. 30 by numerical differences",
}
