"""One report of every table and figure of the paper beside ours, built from result files alone.

``biped-mj report [--results docs/results] --out docs/report.md [--readme README.md]`` reads
the committed result files (no simulation) and writes one Markdown document: a status table
of the paper's Tables 2-13, Figs. 9-15 and Remark 1 (reproduced / differs / not run), the
headline table (the CPG and the three networks on the three grids against the paper), and one
section per table or figure with our numbers beside the paper's (:mod:`.paper`), the ratio to
the CPG on the same configurations, the protocol, the source file and the command that
produced it. Figures are redrawn from the same files (:mod:`biped_mj.viz.report_plots`), so
report and figures never disagree. ``--readme`` rewrites only the block between
``<!-- results:begin -->`` and ``<!-- results:end -->`` of a README with the headline table.

Sources (under ``--results``), each optional: a missing file makes its cells "not run":

* ``cpg_mujoco_{train,val,test}.csv`` (Table 2; the CPG of every ratio), ``cpg_reference_*``,
  ``cpg_wide_*`` (Table 13's CPG), ``<pipeline>_{train,val,test}_full.csv`` (a network on a
  full grid: ``nn_pid``, ``torque``, ``nn_nn``; Figs. 11, 14);
* ``selected_<scenario>_l2-<L2>_m<M>.json`` / ``selected_pid_<arch>.json`` and their
  ``selection_*.csv`` (``biped-mj eval --select``: Tables 4, 5, 7; Figs. 9, 13); the selected
  controller of a scenario is the record with the most walks on its selection sets, the rule
  that chose ``checkpoints/*.pt``;
* self-describing JSON tables ``table*.json`` / ``remark1_dropout.json``:
  ``{"table", "paper", "protocol", "command", "provenance", "rows": [{"controller", "grid",
  "condition", "success_pct", "walks", "configs", "spread_pct", "cpg_ratio", ...}]}``.

Tolerance: a success rate is *reproduced* when it is within ``max(3 points, 2 standard
errors)`` of the paper's, the standard error being the binomial one of our rate on our number
of configurations (see :func:`.verdicts.tolerance_pts`). Tables whose bodies the paper's text
lost are judged by the paper's statements about them (:class:`.paper.Claim`, checked by
:mod:`.claims`).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_mj.errors import BipedError
from biped_mj.reporting import paper
from biped_mj.reporting.claims import claims_status
from biped_mj.reporting.markdown import compared_table, pct_text, rows_table
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import (
    CONTROLLERS,
    NAMES,
    Measured,
    Selection,
    Sources,
    best,
    close,
    config_key,
    fmt_cond,
    grid_csv,
    grid_name,
    moduli,
    physics_text,
    selected,
    selections,
)
from biped_mj.reporting.verdicts import (
    CELL_VERDICTS,
    DOES_NOT_HOLD,
    HOLDS,
    NOT_COMPARED,
    NOT_RUN,
    TOL_PTS,
    TOL_SE,
    compare_cells,
    counts,
    numeric_status,
    paper_cpg,
)

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


JSON_FILES = {
    "Table 3": ("table3_architectures.json",), "Table 5": ("table5_torque.json",),
    "Table 6": ("table6_8_rough.json",), "Table 8": ("table6_8_rough.json",),
    "Table 9": ("table9_mass.json",), "Table 10": ("table10_torque_limit.json",),
    "Table 11": ("table11_cog_zmp.json",), "Table 12": ("table12_stability.json",),
    "Table 13": ("table13_wide.json",), "Remark 1": ("remark1_dropout.json",),
    "Fig. 12": ("table6_8_rough.json",), "Fig. 15": ("table12_stability.json",),
}  # fmt: skip


@dataclass
class Section:
    """One table or figure of the paper: its status, the detail behind it and its text;
    ``tally``: how many cells have each verdict, or statements hold / do not hold."""

    item: str
    status: str
    detail: str
    lines: list[str]
    sources: list[str] = field(default_factory=list)
    tally: dict[str, int] = field(default_factory=dict)


@dataclass
class Report:
    sections: list[Section]
    headline: list[str]
    figures: dict[str, Callable[[Path], None]]  #: file name -> draws it
    #: the sections beyond the paper's items (the RL baseline), Markdown lines
    extra: list[str] = field(default_factory=list)

    def status(self) -> dict[str, str]:
        return {s.item: s.status for s in self.sections}


def _protocol_json(src: Sources, name: str) -> list[str]:
    doc = src.table(name)
    if doc is None:
        return [f"- `{src.rel(name)}`: not there (not run)."]
    out = [f"- source: `{src.rel(name)}` (table {doc.get('table', '?')!r})"]
    if doc.get("protocol") is not None:
        out.append(f"- protocol: `{json.dumps(doc['protocol'], sort_keys=True)}`")
    if doc.get("command"):
        out.append(f"- command: `{doc['command']}`")
    if doc.get("provenance") is not None:
        out.append(f"- provenance: `{json.dumps(doc['provenance'], sort_keys=True)}`")
    return out


def _protocol_csv(src: Sources, name: str) -> list[str]:
    got = src.csv(name)
    if got is None:
        return [f"- `{src.rel(name)}`: not there (not run)."]
    h = got[0]
    ck = ((h.get("job") or {}).get("controller") or {}).get("checkpoint") if isinstance(
        h.get("job"), dict) else None  # fmt: skip
    parts = [f"grid {grid_name(h, name)} ({len(got[1])} configurations)",
             f"engine {h.get('engine') or (h.get('job') or {}).get('engine', 'mujoco')}",
             f"{h.get('seconds', (h.get('job') or {}).get('seconds', 10.0))} s per run",
             f"physics {physics_text(h)}"]  # fmt: skip
    if isinstance(ck, dict):
        parts.append(f"checkpoint {ck.get('path')} (epoch {ck.get('epoch')})")
    out = [f"- `{src.rel(name)}`: " + "; ".join(parts)]
    if h.get("command"):
        out.append(f"  command: `{h['command']}`")
    return out


def _sel_physics(r: dict[str, Any]) -> str:
    """The physics of a selection record's scores: the selection scan's mode (recorded since
    the fast mode exists; exact before), and the mode of each score that says its own."""
    mode = (r.get("physics") or {}).get("mode")
    text = f"{mode} (selection scan)" if mode else "exact (not recorded; the default)"
    own = {k: v["physics"] for k, v in (r.get("scores") or {}).items()
           if isinstance(v, dict) and v.get("physics") and v["physics"] != mode}  # fmt: skip
    if own:
        text += "; " + ", ".join(f"{k} {m}" for k, m in sorted(own.items()))
    return text


def _protocol_sel(s: Selection) -> list[str]:
    r = s.record
    eps = s.epochs()
    prov = r.get("provenance")
    command = prov.get("command") if isinstance(prov, dict) else None
    return [f"- `{s.file}`: run {s.run}, {fmt_cond(s.condition)}; "
            f"{'' if eps is None else f'{eps} epochs trained, '}selected epoch {r.get('epoch')}"
            f" ({r.get('criterion', '?')}; selection sets "
            f"{', '.join(r.get('selection_sets') or [])})"
            f"; {r.get('seconds', '?')} s per run, engine {r.get('engine', '?')}, physics "
            f"{_sel_physics(r)}; checkpoint `{r.get('checkpoint')}` "
            f"(sha256 {str(r.get('sha256', ''))[:12]})",
            f"  command: `{command}`" if command else
            "  command: `biped-mj eval --select` of the run (the command is not in the "
            "record; see docs/results/README.md)"]  # fmt: skip


def _section_numeric(item: str, ms: list[Measured], protocol: list[str], intro: str = "",
                     ignore: tuple[str, ...] = (), extra: list[Measured] = (),
                     prefer: Callable[[Measured], bool] | None = None,
                     unjudged: bool = False) -> Section:  # fmt: skip
    """``unjudged``: also list the measurements of ``ms`` that no cell judged (other
    variants of a cell, or conditions the paper has no cell for)."""
    it = paper.ITEMS[item]
    cmp = compare_cells(it.cells, ms, ignore, prefer)
    if unjudged:  # one row per variant: its largest grid, unless a cell judged it
        def variant(m: Measured) -> tuple:
            return m.controller, m.split, fmt_cond(m.cond())

        judged = {variant(c.ours) for c in cmp if c.ours is not None}
        rest: dict[tuple, list[Measured]] = {}
        for m in ms:
            if variant(m) not in judged:
                rest.setdefault(variant(m), []).append(m)
        extra = list(extra) + [best(v) for _, v in sorted(rest.items(), key=lambda kv:
                                                           (str(kv[0][1]), kv[0][2]))]
    status, detail = numeric_status(cmp)
    lines = ([intro, ""] if intro else []) + compared_table(cmp, list(extra)) + [""] + protocol
    return Section(item, status, detail, lines, tally=counts(cmp))


def _section_claims(item: str, ctx: dict[str, Any], protocol: list[str], have: bool,
                    intro: str = "", table: list[str] = ()) -> Section:  # fmt: skip
    it = paper.ITEMS[item]
    if not have:
        status, detail, results = NOT_RUN, "no result file", [(c, None, "") for c in
                                                              it.claims]  # fmt: skip
    else:
        status, detail, results = claims_status(it, ctx)
    lines = [intro, ""] if intro else []
    lines += ["The extracted text of the paper lost this table's body; it is judged by the "
              "paper's statements about it:", "", "| the paper says | where | ours |",
              "|---|---|---|"]  # fmt: skip
    for c, verdict, evidence in results:
        v = NOT_RUN if not have else {True: HOLDS, False: f"**{DOES_NOT_HOLD}**",
                                      None: "not checked"}[verdict]  # fmt: skip
        lines.append(f"| {c.text} | {c.where} | {v}{': ' + evidence if evidence else ''} |")
    lines += [""] + list(table) + ([""] if table else []) + protocol
    tally = {HOLDS: sum(r[1] is True for r in results),
             DOES_NOT_HOLD: sum(r[1] is False for r in results)} if have else {}
    return Section(item, status, detail, lines, tally=tally)


def build(results: str | Path, figures: str | Path, figures_link: str,
          label: str | None = None) -> Report:  # fmt: skip
    """Everything the report shows, from the files under ``results`` (no simulation).

    ``figures``: where the figures go; ``figures_link``: that folder as the report links it;
    ``label``: the results folder as the report names it (default: as given).
    """
    src = Sources(results, label)
    sels = selections(src)
    chosen = {k: selected(sels, k) for k in ("torque", "position", "pid")}
    figs: dict[str, Callable[[Path], None]] = {}
    sections: list[Section] = []

    def fig(name: str, draw: Callable[[Path], None], caption: str) -> list[str]:
        figs[name] = draw
        return [f"![{caption}]({figures_link}/{name})", ""]

    cpg_full = {s: grid_csv(src, f"cpg_mujoco_{s}.csv", "cpg") for s in SPLITS}
    ref_full = {s: grid_csv(src, f"cpg_reference_{s}.csv", "cpg", "reference engine")
                for s in SPLITS}  # fmt: skip
    wide_full = {s: grid_csv(src, f"cpg_wide_{s}.csv", "cpg", "wide preset") for s in SPLITS}
    full = {c: {s: grid_csv(src, f"{c.replace('+', '_')}_{s}_full.csv", c) for s in SPLITS}
            for c in ("torque", "nn+pid", "nn+nn")}  # fmt: skip
    # the full-grid network files name their checkpoint; tie them to the selected record
    for c, scen in (("torque", "torque"), ("nn+pid", "position"), ("nn+nn", "pid")):
        if chosen[scen] is not None:
            for m in full[c].values():
                if m is not None:
                    m.condition.update(chosen[scen].condition)
                    m.note = ", ".join(x for x in (f"selected run {chosen[scen].run}", m.note)
                                       if x)  # fmt: skip
    rough = src.table_rows("table6_8_rough.json")

    # ---------------------------------------------------------------- Table 2
    ms = [m for m in cpg_full.values() if m]
    extra = [m for m in ref_full.values() if m]
    for m in extra:
        m.grid = f"{m.grid} (reference engine)"
    prot = [line for s in SPLITS for line in _protocol_csv(src, f"cpg_mujoco_{s}.csv")]
    sec = _section_numeric(
        "Table 2", ms, prot, "The CPG with Taga's parameters on the paper's three grids, 10 s "
        "per configuration, the paper's success test. The reference engine (an independent "
        "implementation of the same equations) is shown below for comparison, not judged.",
        extra=extra)  # fmt: skip
    sec.lines += _table2_train(src)
    sections.append(sec)

    # ---------------------------------------------------------------- Table 3
    t3 = src.table("table3_architectures.json")
    t3m = src.table_rows("table3_architectures.json")
    sections.append(_section_claims(
        "Table 3", {"measured": t3m, "rows": (t3 or {}).get("rows", [])},
        _protocol_json(src, "table3_architectures.json"), t3 is not None,
        table=rows_table(t3m)))  # fmt: skip

    # ---------------------------------------------------------------- Table 4
    pid_sels = [s for s in sels if s.scenario == "pid"]
    t4 = ["| replacement | val loss (eq. 15) | MSE train / val / test (scaled) | walks (NN + NN, "
          "selection sets) |", "|---|---|---|---|"]  # fmt: skip
    for s in pid_sels:
        mse = s.record.get("mse") or {}
        vl = s.record.get("val_loss")
        n_sel = sum(int(s.record["scores"][x]["n"]) for x in s.record.get("selection_sets") or []
                    if x in s.record["scores"])  # fmt: skip
        label = str(s.condition.get("architecture"))
        if "M" in s.condition:
            label += f", M {s.condition['M']}"
        t4.append(f"| {label} | "
                  f"{'' if vl is None else format(float(vl), '.3g')} | "
                  + " / ".join(f"{mse[k]:.3g}" for k in SPLITS if k in mse)
                  + f" | {s.val_walks()} of {n_sel} |")
    sections.append(_section_claims(
        "Table 4", {"selections": sels}, [p for s in pid_sels for p in _protocol_sel(s)],
        bool(pid_sels), "PID replacements trained on the PID's own rollouts, each judged "
        "with the selected position network (NN + NN).", t4 if pid_sels else []))  # fmt: skip

    # ---------------------------------------------------------------- Table 5
    tor = [s for s in sels if s.scenario == "torque"]
    ms5 = [m for s in tor for m in s.measured(src)] + src.table_rows("table5_torque.json")
    ms5 += [m for m in full["torque"].values() if m]
    prot = [p for s in tor for p in _protocol_sel(s)] + _protocol_json(src, "table5_torque.json")
    state = (chosen["torque"].condition.get("initial_state", "zero") if chosen["torque"]
             else "zero")  # fmt: skip
    sections.append(_section_numeric(
        "Table 5", ms5, prot, "Each (L2, M) run's checkpoint selected by its validation "
        "success; a cell shows the largest grid we evaluated it on (the quarter grids `sub2_*` "
        "unless `table5_torque.json` or a full-grid file has more). Where a cell was run both "
        f"with the paper's zero initial LSTM state and with a learned one, the variant of the "
        f"selected torque network ({state} state) is judged; the other is listed below the "
        "judged cells, as are our cells the paper's table has no number for.",
        prefer=lambda m: m.cond().get("initial_state", "zero") == state,
        unjudged=True))  # fmt: skip

    # ---------------------------------------------------------------- Tables 6 and 8
    def rough_rows(ctrls: tuple[str, ...]) -> list[Measured]:
        out = [m for m in rough if m.controller in ctrls]
        # a full-grid cell (one terrain seed) carries the terrain-seed spread of the same
        # controller, split and roughness on the quarter grids' three seeds
        seeded = {(m.controller, m.split, f"{m.cond()['roughness']:g}"): m for m in out
                  if m.spread is not None}  # fmt: skip
        for m in out:
            sub = seeded.get((m.controller, m.split, f"{m.cond()['roughness']:g}"))
            if m.spread is None and sub is not None and (m.configs or 0) > (sub.configs or 0):
                m.spread = sub.spread
        own = {(m.controller, m.split) for m in out if close(m.cond()["roughness"], 0.0)}
        for c in ctrls:  # the roughness-0 row from the flat-ground results, where the
            flat: list[Measured] = []  # rough-terrain file has none of its own
            if c == "cpg":
                flat = [m for m in cpg_full.values() if m]
            else:
                scen = {"torque": "torque", "nn+pid": "position", "nn+nn": "pid"}[c]
                if chosen[scen] is not None:
                    flat = chosen[scen].measured(src)
                flat += [m for m in full[c].values() if m]
            out += [m for m in flat if (m.controller, m.split) not in own]
        return out

    for item, ctrls in (("Table 6", ("cpg", "torque")), ("Table 8", ("cpg", "nn+pid", "nn+nn"))):
        have = src.table("table6_8_rough.json") is not None
        sections.append(_section_numeric(
            item, rough_rows(ctrls), _protocol_json(src, "table6_8_rough.json"),
            "Rough terrain: the selected controllers on terrains of rising roughness. Where "
            "a cell was run on a full grid (terrain seed 0) it is judged there, and +/- is the "
            "sample standard deviation over terrain seeds 0-2 of the same cell on the "
            "quarter grid. The roughness-0 row is the flat-ground result of the selected "
            "controllers (Tables 2, 5 and 7) where the rough-terrain table has none"
            + ("." if have else "; the rough-terrain runs (`table6_8_rough.json`) are not "
               "there: not run.")))  # fmt: skip

    # ---------------------------------------------------------------- Table 7
    pos = [s for s in sels if s.scenario == "position"]
    ms7 = [m for s in pos for m in s.measured(src)] + [m for m in full["nn+pid"].values() if m]
    ms7 += src.table_rows("table7_position.json")
    prot = [p for s in pos for p in _protocol_sel(s)] + [
        line for s in SPLITS for line in _protocol_csv(src, f"nn_pid_{s}_full.csv")]
    sections.append(_section_numeric(
        "Table 7", ms7, prot, "Each (L2, M) run of the position network with the PID "
        "(`checkpoints/pid.json`), its checkpoint selected by validation success; the "
        "selected run was also evaluated on the full grids."))  # fmt: skip
    sections.sort(key=lambda s: paper.ORDER.index(s.item))

    # ---------------------------------------------------------------- Table 9
    t9 = src.table_rows("table9_mass.json")
    sections.append(_section_claims(
        "Table 9", {"measured": t9}, _protocol_json(src, "table9_mass.json"),
        src.table("table9_mass.json") is not None, table=rows_table(t9)))  # fmt: skip

    # ---------------------------------------------------------------- Table 10
    t10 = [_table10_column(m) for m in src.table_rows("table10_torque_limit.json")]
    sections.append(_section_numeric(
        "Table 10", t10, _protocol_json(src, "table10_torque_limit.json"),
        "Joint torques limited to 25 % of the CPG's largest training torque; the paper's "
        "columns are the CPG and the networks retrained (the torque networks on the clipped "
        "data, the PID's gains searched again, the replacement on the PID's data) under the "
        "limit. The unchanged networks are listed below the judged cells.",
        unjudged=True))  # fmt: skip

    # ---------------------------------------------------------------- Table 11, 12
    for item, name in (("Table 11", "table11_cog_zmp.json"),
                       ("Table 12", "table12_stability.json")):  # fmt: skip
        doc = src.table(name)
        rows = (doc or {}).get("rows", [])
        tab = []
        if item == "Table 11" and rows:
            tab = ["| controller | grid | COG satisfied | ZMP satisfied |", "|---|---|---|---|"]
            tab += [f"| {NAMES.get(str(r.get('controller')), r.get('controller'))} | "
                    f"{r.get('grid', '')} | {pct_text(r.get('cog_share_pct'))} | "
                    f"{pct_text(r.get('zmp_share_pct'))} |" for r in rows]  # fmt: skip
        if item == "Table 12" and rows:
            tab = ["| controller | eigenvalues | moduli |", "|---|---|---|"]
            tab += [f"| {NAMES.get(str(r.get('controller')), r.get('controller'))} | "
                    f"{json.dumps(r.get('eigenvalues'))} | "
                    f"{', '.join(f'{v:.4f}' for v in moduli(r))} |" for r in rows]
            pts = _eig_points(rows)
            if pts:
                tab += [""] + fig("table12_eigenvalues.png", lambda p, pts=pts: _unit(p, pts),
                                  "Table 12 eigenvalues")  # fmt: skip
        sections.append(_section_claims(item, {"rows": rows}, _protocol_json(src, name),
                                        doc is not None, table=tab))  # fmt: skip

    # ---------------------------------------------------------------- Table 13
    t13 = src.table_rows("table13_wide.json")
    wide = {s: m for s, m in wide_full.items() if m}
    taga = {s: m for s, m in cpg_full.items() if m}
    t13_ms = t13 + ([] if any(m.controller == "cpg" for m in t13) else list(wide.values()))
    facts = paper.ITEMS["Table 13"].facts
    ramps = _walk_ramps(src)
    tab = rows_table(t13_ms) + [
        "", f"Walkable ramp range on the training grid (the paper: {facts['ramp_range_before']} "
        f"-> {facts['ramp_range_after']} deg, +{facts['ramp_range_increase_pct']} %): ours "
        + ", ".join(f"{k} {v}" for k, v in ramps.items())
        + " (the grid's own bounds are [-7, 7] deg)."]  # fmt: skip
    sec = _section_claims(
        "Table 13", {"measured": t13_ms, "wide": wide, "taga": taga},
        _protocol_json(src, "table13_wide.json") + [
            line for s in SPLITS for line in _protocol_csv(src, f"cpg_wide_{s}.csv")],
        bool(t13) or bool(wide),
        "Remark 2: a retuned CPG (ours: `--cpg-preset wide`, CMA-ES) and networks trained on "
        "its data.", tab)  # fmt: skip
    if not t13 and sec.status in (HOLDS, DOES_NOT_HOLD):
        sec.detail += "; the networks on the wide CPG's data are not run"
        sec.status = sec.status if sec.status == DOES_NOT_HOLD else NOT_RUN
        sec.detail = "CPG part only: " + sec.detail
    sections.append(sec)

    # ---------------------------------------------------------------- Remark 1
    r1 = src.table_rows("remark1_dropout.json")
    sections.append(_section_claims(
        "Remark 1", {"measured": r1}, _protocol_json(src, "remark1_dropout.json"),
        src.table("remark1_dropout.json") is not None, table=rows_table(r1)))  # fmt: skip

    # ---------------------------------------------------------------- Figs. 9 and 13
    for item, scen in (("Fig. 9", "torque"), ("Fig. 13", "position")):
        s = chosen[scen]
        if s is None or s.curve is None:
            sections.append(Section(item, NOT_RUN, "no selection record with its curve",
                                    ["No `selection_<run>.csv` of a selected run."]))
            continue
        facts = paper.ITEMS[item].facts
        sec = _section_numeric(
            item, s.measured(src), _protocol_sel(s),
            f"Walking success of the selected run ({s.run}) at each saved checkpoint. The "
            f"paper's selected run is L2 = {facts['l2']:g}, M = {facts['M']}, selected at "
            f"epoch {facts['selected_epoch']}; ours is {fmt_cond(s.condition)}, selected at "
            f"epoch {s.record.get('epoch')} of {s.epochs()}. The cells compare the selected "
            "checkpoint with the paper's selected one.", ignore=("l2", "M"))  # fmt: skip
        name = f"fig{int(item.split()[1]):02d}_{scen}_selection.png"
        sec.lines[2:2] = fig(name, lambda p, s=s, item=item: _selection_fig(p, s, item),
                             f"{item}: {s.run}")  # fmt: skip
        sections.append(sec)

    # ---------------------------------------------------------------- Fig. 10
    f10 = src.json("fig10_torque_mse.json", "per-pattern MSE record")
    if f10 is not None and not isinstance(f10.get("splits") if isinstance(f10, dict) else None,
                                          dict):  # fmt: skip
        raise BipedError(f"{src.root / 'fig10_torque_mse.json'}: a per-pattern MSE record "
                         "needs an object with a 'splits' object")  # fmt: skip
    if f10 is None:
        sections.append(Section("Fig. 10", NOT_RUN, "no `fig10_torque_mse.json`", [
            "The per-pattern MSE between the CPG's and the selected network's torques is not "
            "in the results (`biped-mj mse checkpoints/torque.pt --out "
            "docs/results/fig10_torque_mse.json`)."]))  # fmt: skip
    else:
        splits = {k: v for k, v in (f10.get("splits") or {}).items() if v.get("patterns")}
        ck = f10.get("checkpoint") or {}
        tab = ["| data set | patterns | mean MSE (scaled) | boundary patterns | boundary / "
               "interior mean MSE |", "|---|---|---|---|---|"] + [
            f"| {k} | {v['patterns']} | {v['mean']:.4g} | {sum(v.get('boundary', []))} | "
            + (f"{v['outer_share']:.2f}" if v.get("outer_share") is not None else "") + " |"
            for k, v in splits.items()] + [
            "", f"Network: `{ck.get('path')}` (epoch {ck.get('epoch')}, sha256 "
            f"`{str(ck.get('sha256'))[:12]}`); boundary = the lowest and highest u0 of each "
            "ramp and the lowest and highest ramp of each u0 among the set's patterns."]
        if splits:
            tab += [""] + fig("fig10_torque_mse.png", lambda p, sp=splits: _mse_fig(p, sp),
                              "Fig. 10 per-pattern MSE")  # fmt: skip
        sections.append(_section_claims(
            "Fig. 10", {"fig10": splits}, [
                f"- source: `{src.rel('fig10_torque_mse.json')}`",
                f"- command: `{f10.get('command')}`",
                f"- provenance: `{json.dumps(f10.get('provenance'), sort_keys=True)}`"],
            bool(splits), "The selected torque network's approximation error on every pattern "
            "of its data sets.", tab))  # fmt: skip

    # ---------------------------------------------------------------- Figs. 11 and 14
    for item, c, cpg_name in (("Fig. 11", "torque", "torque"), ("Fig. 14", "nn+pid", "nn_pid")):
        have = {s: m for s, m in full[c].items() if m}
        if not have:
            sections.append(Section(item, NOT_RUN, f"no `{cpg_name}_<grid>_full.csv`", [
                f"The map needs the selected {NAMES[c]}'s verdict on every configuration of a "
                f"full grid (`{cpg_name}_{{train,val,test}}_full.csv`); not in the results."]))
            continue
        sec = _section_numeric(
            item, list(have.values()),
            [line for s in have for line in _protocol_csv(src, f"{cpg_name}_{s}_full.csv")],
            f"The selected {NAMES[c]} against the CPG on every configuration of the full grids; "
            "the cells compare with the paper's selected controller.",
            ignore=("l2", "M"))  # fmt: skip
        name = f"fig{int(item.split()[1]):02d}_{cpg_name}_maps.png"
        sec.lines[2:2] = fig(name, lambda p, c=c, item=item, cn=cpg_name: _maps_fig(
            p, src, cn, c, item), f"{item} maps")  # fmt: skip
        sections.append(sec)

    # ---------------------------------------------------------------- Fig. 12
    t6 = [m for m in rough if m.controller in ("cpg", "torque")]
    if not t6:
        sections.append(Section("Fig. 12", NOT_RUN, "no `table6_8_rough.json`", [
            "Success against the roughness multiplier needs the rough-terrain runs."]))
    else:
        sec = _section_numeric("Fig. 12", t6, _protocol_json(src, "table6_8_rough.json"),
                               "Success against the roughness multiplier (Table 6's "
                               "rows).")  # fmt: skip
        sec.lines[2:2] = fig("fig12_roughness.png", lambda p: _rough_fig(p, t6), "Fig. 12")
        sections.append(sec)

    # ---------------------------------------------------------------- Fig. 15
    doc = src.table("table12_stability.json")
    traj = [r for r in (doc or {}).get("rows", []) if isinstance(r.get("trajectory"), dict)]
    if not traj:
        sections.append(Section("Fig. 15", NOT_RUN, "no limit-cycle trajectories", [
            "Needs `table12_stability.json` rows with a `trajectory` "
            "(`{\"x2\": [...], \"x1_dot\": [...], \"x2_dot\": [...]}`)."]))
    else:
        lines = fig("fig15_limit_cycles.png", lambda p: _cycles_fig(p, traj), "Fig. 15")
        # a limit cycle is what the figure shows: a walk that never settled has none
        unsettled = [NAMES.get(str(r.get("controller")), str(r.get("controller")))
                     for r in traj if r.get("settled") is False]  # fmt: skip
        stable = all(moduli(r) and max(moduli(r)) < 1 for r in traj)
        ok = stable and not unsettled
        detail = ("drawn from the stability runs: every walk settles to a limit cycle with its "
                  "moduli inside the unit circle" if ok else
                  "drawn from the stability runs; " + (f"no settled limit cycle: "
                  f"{', '.join(unsettled)}" if unsettled else "a modulus outside the unit "
                  "circle"))  # fmt: skip
        # the figure's statement: each controller walks on a stable limit cycle
        sections.append(Section("Fig. 15", HOLDS if ok else DOES_NOT_HOLD, detail,
                                lines + _protocol_json(src, "table12_stability.json"),
                                tally={HOLDS: int(ok), DOES_NOT_HOLD: int(not ok)}))

    sections.sort(key=lambda s: paper.ORDER.index(s.item))
    headline, head_fig = _headline(src, cpg_full, full, chosen, rough)
    figs["headline.png"] = head_fig
    return Report(sections, headline, figs, _rl_lines(results, figs, figures_link))


def _rl_lines(results: str | Path, figs: dict[str, Callable[[Path], None]],
              figures_link: str) -> list[str]:  # fmt: skip
    """The RL baseline's section (docs/rl.md), when its result files exist."""
    from biped_mj.files import read_json
    from biped_mj.reporting import rl

    s = rl.summary(results)
    if s is None:
        return []
    cost_file = Path(results) / "rl" / "imitation_cost.json"
    cost = read_json(cost_file, "imitation cost") if cost_file.is_file() else {}
    fig = rl.curve_figure(s, results)

    def draw(path: Path) -> None:
        from biped_mj.viz.maps import rl_curve

        rl_curve(path, **fig)

    figs["rl_curve.png"] = draw
    return rl.markdown(s, f"{figures_link}/rl_curve.png") + rl.cost_lines(cost)


def _table2_train(src: Sources) -> list[str]:
    """Why our CPG's train cell is short of the paper's while val and test agree: the grid's
    points against the paper's stated ranges and counts; our success inside and outside the
    training ranges on the other grids, and the paper's outside rate that its own numbers
    imply; the dt sensitivity of the training grid's map boundary (``table2_train/``)."""
    from biped_mj.experiments.grid import grid_points

    got = {s: src.csv(f"cpg_mujoco_{s}.csv") for s in SPLITS}
    if any(v is None for v in got.values()):
        return []
    pts = grid_points("train")
    u, r = sorted({float(x) for x in pts[:, 0]}), sorted({float(x) for x in pts[:, 1]})
    rows = got["train"][1]
    ours_train = 100.0 * sum(bool(x["success"]) for x in rows) / len(rows)
    paper_train = paper.cpg_pct("train")
    out = ["", "### The training cell", "",
           f"Our CPG walks {ours_train:.2f} % of the training grid, "
           f"{ours_train - paper_train:+.2f} points from the paper's {paper_train:g} %, while val "
           "and test agree. What we checked:", "",
           f"- **The grid.** {len(u)} u0 values evenly spaced over [{u[0]:g}, {u[-1]:g}] (step "
           f"{u[1] - u[0]:.4f}) and {len(r)} ramps over [{r[0]:g}, {r[-1]:g}] deg (step "
           f"{r[1] - r[0]:.4f}): {len(pts)} configurations, as the paper states (40 values in "
           "[3 10], 31 in [-7, 7], 1240 combinations)."]  # fmt: skip
    inside = lambda x: 3 <= x["u0"] <= 10 and -7 <= x["ramp_deg"] <= 7  # noqa: E731
    parts, wider = [], []
    for s in ("val", "test"):
        g = got[s][1]
        ins, outs = [x for x in g if inside(x)], [x for x in g if not inside(x)]
        rate_in = 100.0 * sum(bool(x["success"]) for x in ins) / len(ins)
        rate_out = 100.0 * sum(bool(x["success"]) for x in outs) / len(outs)
        implied = (paper.cpg_pct(s) * len(g) - paper_train * len(ins)) / len(outs)
        wider.append(implied < rate_out)
        parts.append(f"{s}: {rate_in:.2f} % of its {len(ins)} configurations inside the training "
                     f"ranges and {rate_out:.2f} % of the {len(outs)} outside; had the paper's "
                     f"CPG walked {paper_train:g} % inside as on its training grid, its {s} total "
                     f"of {paper.cpg_pct(s):g} % would leave {implied:.2f} % outside")  # fmt: skip
    verdict = (" So the paper's walking region is more concentrated inside the training ranges "
               "than ours, and ours reaches further out: the two maps differ in shape, which the "
               "grids cannot change." if all(wider) else "")
    out.append("- **Inside and outside the training ranges.** Our CPG on the other grids: "
               + "; ".join(parts) + "." + verdict)
    base = {config_key(x): bool(x["success"]) for x in rows}
    dts = []
    for name in sorted(src.root.glob("table2_train/boundary_exact_dt*.csv")):
        b = src.csv(f"table2_train/{name.name}")
        if b is None:
            continue
        dt = float(name.stem.rpartition("dt")[2])
        walks = sum(bool(x["success"]) for x in b[1])
        flips = sum(bool(x["success"]) != base.get(config_key(x)) for x in b[1])
        ref = sum(base.get(config_key(x), False) for x in b[1])
        dts.append((dt, walks, flips, len(b[1]), ref))
    if dts:
        n, ref = dts[0][3], dts[0][4]
        need = round(paper_train * len(rows) / 100) - sum(base.values())
        out.append(
            f"- **The step size.** The {n} configurations on the boundary of the training map "
            f"(a walk beside a fall) walk {ref} times at the exact mode's 1e-4 s; run again in "
            "the exact mode (RK4) at other steps: " + "; ".join(
                f"{dt:g} s: {w} walks, {f} verdicts flipped" for dt, w, f, _, _ in sorted(dts))
            + f". Reaching the paper's count would take {need} more walks.")
    return out


#: Table 10's retrained columns (``biped-mj robustness --table 10``'s controller names) as the
#: paper's cells: controller and the L2 of the paper's column
_TABLE10_COLUMNS = {"nn+pid_limit": ("nn+pid", 0.05), "nn+nn_limit": ("nn+nn", 0.0)}


def _table10_column(m: Measured) -> Measured:
    """A Table 10 row named as its paper cell: ``torque_l2-<L2>`` the torque network
    retrained at that L2, ``nn+pid_limit`` / ``nn+nn_limit`` the retuned PID and the retrained
    replacement; the column's name stays in the condition."""
    name = m.controller
    if name.startswith("torque_l2-"):
        m.controller, l2 = "torque", float(name[len("torque_l2-"):])
    elif name in _TABLE10_COLUMNS:
        m.controller, l2 = _TABLE10_COLUMNS[name]
    else:
        return m
    m.condition = {**m.condition, "l2": l2, "column": name}
    return m


def _eig_points(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for r in rows:
        re_, im = [], []
        for e in r.get("eigenvalues") or []:
            try:
                if isinstance(e, list | tuple) and len(e) == 2:
                    z = complex(float(e[0]), float(e[1]))
                elif isinstance(e, dict):
                    z = complex(float(e.get("re", 0)), float(e.get("im", 0)))
                elif isinstance(e, str):
                    z = complex(e.replace(" ", "").replace("i", "j"))
                else:
                    z = complex(float(e))
            except (TypeError, ValueError):
                continue
            re_.append(z.real)
            im.append(z.imag)
        if re_:
            c = str(r.get("controller"))
            out.append({"label": NAMES.get(c, c), "re": re_, "im": im})
    return out


def _walk_ramps(src: Sources) -> dict[str, str]:
    out = {}
    for name, label in (("cpg_mujoco_train.csv", "Taga's"), ("cpg_wide_train.csv", "wide")):
        got = src.csv(name)
        if got:
            r = [float(x["ramp_deg"]) for x in got[1] if x["success"]]
            out[label] = f"[{min(r):.2f}, {max(r):.2f}]" if r else "none"
    return out


# --------------------------------------------------------------------------- headline


def _d4_torque(src: Sources, split: str) -> Measured | None:
    """The selected torque network on the quarter grid of ``split`` under the plant's ankle
    gate (Decision D4): the current selection's exact-mode confirmation
    (``torque_d4/sub2_<split>_exact.csv``) where it exists, else ``eval/ankle_gate.sh``'s
    ``ankle_gate/sub2_<split>_removed[_exact].csv`` (the exact mode's first)."""
    for name in (f"torque_d4/sub2_{split}_exact.csv",
                 f"ankle_gate/sub2_{split}_removed_exact.csv",
                 f"ankle_gate/sub2_{split}_removed.csv"):  # fmt: skip
        got = src.csv(name)
        if got is not None:
            break
    else:
        return None
    header, rows = got
    walks, n = sum(bool(r["success"]) for r in rows), len(rows)
    cpg = src.cpg_on(f"sub2_{split}", rows)
    phys = ((header.get("job") or {}).get("physics") or {}).get("mode", "exact")
    return Measured("torque", f"sub2_{split}", 100.0 * walks / n if n else math.nan, walks, n,
                    cpg_walks=None if cpg is None else cpg[0],
                    cpg_ratio=None if not cpg or not cpg[0] else walks / cpg[0],
                    source=name, note=f"plant ankle gate D4, {phys} mode")  # fmt: skip


def _seed_spread(src: Sources) -> list[str]:
    """The headline's seed table: each network's training seeds on the full grids (fast
    mode), mean +- sample std [min - max] of the success and of the ratio to the CPG, and
    whether the paper's number lies below every seed (``seeds.json``, ``biped-mj seeds``)."""
    doc = src.json("seeds.json", "seeds summary")
    if not isinstance(doc, dict) or not doc.get("networks"):
        return []
    out = ["", f"Training seeds (`{src.rel('seeds.md')}`): the shipped network (seed 0) and the "
           "same protocol's other seeds, each selected the same way, on the full grids in the "
           "fast mode; mean +- sample std [min - max] of the success, then of the ratio to the "
           "CPG; *paper below*: the paper's number lies below every seed's.", "",
           "| network | seeds | " + " | ".join(SPLITS) + " |", "|---|---|" + "---|" * len(SPLITS)]
    for name, net in doc["networks"].items():
        st = net.get("stats") or {}
        if not st:
            continue
        n = max(v["seeds"] for v in st.values())
        cells = []
        for s in SPLITS:
            v = st.get(s)
            if v is None:
                cells.append("-")
                continue
            if n < 2:  # the shipped seed alone: no spread, nothing to be below
                cells.append(f"{v['mean_pct']:.2f} % (the shipped seed only; its other seeds "
                             f"not run yet); paper {v['paper_pct']:g} %")  # fmt: skip
                continue
            sd = "" if v.get("sd_pct") is None else f" +- {v['sd_pct']:.2f}"
            text = f"{v['mean_pct']:.2f}{sd} % [{v['min_pct']:.2f} - {v['max_pct']:.2f}]"
            if v.get("mean_ratio") is not None:
                rsd = "" if v.get("sd_ratio") is None else f" +- {v['sd_ratio']:.2f}"
                text += (f", x{v['mean_ratio']:.2f}{rsd} [{v['min_ratio']:.2f} - "
                         f"{v['max_ratio']:.2f}]")  # fmt: skip
            below = v["paper_below_min_pct"]
            text += (f"; paper {v['paper_pct']:g} %: {'below' if below else '**not below**'}"
                     " every seed")  # fmt: skip
            cells.append(text)
        ctrl = net.get("controller", name)
        out.append(f"| {NAMES.get(ctrl, ctrl)} (`{name}.pt`) | {n} | " + " | ".join(cells) + " |")
    for net in doc["networks"].values():
        out += [f"- {w}." for w in net.get("warnings") or []]
    return out


def _headline(src, cpg_full, full, chosen, rough) -> tuple[list[str], Callable[[Path], None]]:
    top: dict[tuple[str, str], Measured | None] = {}
    for s in SPLITS:
        top[("cpg", s)] = cpg_full[s]
        for c, scen in (("torque", "torque"), ("nn+pid", "position"), ("nn+nn", "pid")):
            cands = [m for m in rough if m.controller == c and m.split == s
                     and close(m.cond().get("roughness", 0), 0)]  # fmt: skip
            if chosen[scen] is not None:
                cands += [m for m in chosen[scen].measured(src) if m.split == s]
            if full[c][s] is not None:
                cands.append(full[c][s])
            d4 = _d4_torque(src, s) if c == "torque" else None
            if d4 is not None:  # the current plant (D4) before an ungated result of its size
                cands = [d4] + [m for m in cands if (m.configs or 0) > (d4.configs or 0)]
            top[(c, s)] = best(cands)
    lines = ["| controller | " + " | ".join(f"{s}: ours | {s}: paper" for s in SPLITS) + " |",
             "|---|" + "---|---|" * len(SPLITS)]  # fmt: skip
    for c in CONTROLLERS:
        cells = []
        for s in SPLITS:
            m = top[(c, s)]
            p, cell = paper.selected_pct(c, s)
            ours = "not run" if m is None else (
                f"{m.pct:.2f} % ({m.grid}{'' if m.cpg_ratio is None else f', x{m.cpg_ratio:.2f} CPG'})")  # noqa: E501
            pc = paper_cpg(cell)
            pr = "" if c == "cpg" or not pc else f", x{p / pc:.2f}"
            cells.append(f"{ours} | {p:g} %{pr}")
        lines.append(f"| {NAMES[c]} | " + " | ".join(cells) + " |")
    for c in CONTROLLERS:
        notes = sorted({top[(c, s)].note for s in SPLITS if top[(c, s)] is not None
                        and top[(c, s)].note})  # fmt: skip
        if notes:
            lines.append("")
            lines.append(f"{NAMES[c]}: {'; '.join(notes)}.")
    lines += _seed_spread(src)

    def draw(path: Path) -> None:
        from biped_mj.viz.report_plots import COLOURS, grouped_bars

        series = []
        for c in CONTROLLERS:
            series.append({"label": f"{NAMES[c]} (ours)", "colour": COLOURS[c], "values": [
                math.nan if top[(c, s)] is None else top[(c, s)].pct for s in SPLITS]})
            series.append({"label": f"{NAMES[c]} (paper)", "colour": COLOURS[c], "hatch": "//",
                           "values": [paper.selected_pct(c, s)[0] for s in SPLITS]})
        grouped_bars(list(SPLITS), series, path, "Headline: selected controllers vs the paper "
                     "(Tables 2, 5, 7, 8)", "walking success (% of configurations)",
                     "grid (the paper's data sets; ours: full or quarter grid, see the table)")

    return lines, draw


# --------------------------------------------------------------------------- figures


def _selection_fig(path: Path, s: Selection, item: str) -> None:
    from biped_mj.viz.report_plots import curves

    head, rows = s.curve
    sets = [c[: -len("_rate")] for c in (rows[0] if rows else {}) if c.endswith("_rate")]
    series = []
    for name in sets:
        pts = [(r["epoch"], 100 * r[f"{name}_rate"]) for r in rows
               if r.get(f"{name}_rate") is not None]  # fmt: skip
        if len(pts) >= 1:
            series.append({"label": name, "x": [p[0] for p in pts], "y": [p[1] for p in pts]})
    facts = paper.ITEMS[item].facts
    curves(series, path, f"{item} (paper p. {paper.ITEMS[item].page}): walking success during "
           f"training, {s.run}", "training epoch (1)", "walking success (% of configurations)",
           [(float(s.record.get("epoch")), f"selected: {s.record.get('epoch')}")],
           note=f"paper: L2 = {facts['l2']:g}, M = {facts['M']}, selected at epoch "
           f"{facts['selected_epoch']}")  # fmt: skip


def _maps_fig(path: Path, src: Sources, name: str, controller: str, item: str) -> None:
    from biped_mj.viz.report_plots import outcome_maps

    panels = []
    for s in SPLITS:
        got, cpg = src.csv(f"{name}_{s}_full.csv"), src.csv(f"cpg_mujoco_{s}.csv")
        if got is None or cpg is None:
            continue
        verdict = {config_key(r): bool(r["success"]) for r in cpg[1]}
        rows = [r for r in got[1] if config_key(r) in verdict]
        net = [bool(r["success"]) for r in rows]
        panels.append({"title": f"{s}: {NAMES[controller]} {sum(net)}/{len(rows)}, CPG "
                       f"{sum(verdict[config_key(r)] for r in rows)}/{len(rows)}",
                       "u0": [r["u0"] for r in rows], "ramp_deg": [r["ramp_deg"] for r in rows],
                       "net": net, "cpg": [verdict[config_key(r)] for r in rows]})  # fmt: skip
    outcome_maps(panels, path, f"{item} (paper p. {paper.ITEMS[item].page}): selected "
                 f"{NAMES[controller]} vs CPG, full grids")  # fmt: skip


def _rough_fig(path: Path, ms: list[Measured]) -> None:
    from biped_mj.viz.report_plots import COLOURS, curves

    series = []
    for c in ("cpg", "torque"):
        for s, marker in zip(SPLITS, ("o", "s", "^"), strict=True):
            pts = sorted((float(m.cond().get("roughness", 0)), m.pct) for m in ms
                         if m.controller == c and m.split == s)  # fmt: skip
            if pts:
                series.append({"label": f"{NAMES[c]} {s} (ours)", "x": [p[0] for p in pts],
                               "y": [p[1] for p in pts], "colour": COLOURS[c],
                               "marker": marker})  # fmt: skip
            pp = sorted((x.cond()["roughness"], x.pct) for x in paper.TABLE6
                        if x.controller == c and x.split == s)  # fmt: skip
            series.append({"label": f"{NAMES[c]} {s} (paper)", "x": [p[0] for p in pp],
                           "y": [p[1] for p in pp], "colour": COLOURS[c], "marker": marker,
                           "dashed": True})  # fmt: skip
    curves(series, path, "Fig. 12 (paper p. 19): walking success vs terrain roughness",
           "roughness multiplier (m per unit normal deviate)",
           "walking success (% of configurations)")  # fmt: skip


def _mse_fig(path: Path, splits: dict[str, dict[str, Any]]) -> None:
    from biped_mj.viz.report_plots import error_maps

    error_maps(splits, path, f"Fig. 10 (paper p. {paper.ITEMS['Fig. 10'].page}): torque "
               "network's MSE per pattern against the CPG's torques")


def _unit(path: Path, pts: list[dict[str, Any]]) -> None:
    from biped_mj.viz.report_plots import unit_circle

    unit_circle(pts, path, "Table 12: Poincaré-map eigenvalues, u0 = 6.41, ramp 0")


def _cycles_fig(path: Path, rows: list[dict[str, Any]]) -> None:
    from biped_mj.viz.report_plots import phase_portraits

    def where(r: dict[str, Any]) -> str:
        u0, ramp = r.get("u0"), r.get("ramp_deg")
        return "" if u0 is None else f" (u0 = {float(u0):.2f}, ramp {float(ramp or 0):g})"

    panels = [{"title": NAMES.get(str(r.get("controller")), str(r.get("controller"))) + where(r),
               "x2": r["trajectory"].get("x2", []), "x1_dot": r["trajectory"].get("x1_dot", []),
               "x2_dot": r["trajectory"].get("x2_dot", [])} for r in rows]  # fmt: skip
    phase_portraits(panels, path, "Fig. 15 (paper p. 24; the paper's at u0 = 6.41, ramp 0): "
                    "limit cycles of the hip states")  # fmt: skip


# ----------------------------------------------------------------------------- rendering


def markdown(rep: Report, command: str, figures_link: str) -> str:
    """The report as Markdown (no time stamps: the same files give the same bytes)."""
    out = [
        "# The paper's tables and figures beside ours",
        "",
        f"Generated by `{command}`"
        + (" (OUT: a folder outside the repository)" if "--out OUT" in command else "")
        + " from the committed "
        "result files alone (no simulation); do not edit by hand. The paper: Çatalbaş & "
        "Morgül, *Two-Legged Robot Motion Control With Recurrent Neural Networks*; its numbers "
        "are kept in `biped_mj/reporting/paper.py` with their table and page (PDF pages, "
        "counted from 1).",
        "",
        "**Status.** A table with the paper's numbers is judged cell by cell: *reproduced*: "
        "within the tolerance of the paper's; *exceeds* / *short*: a network's success above / "
        "below the paper's by more than the tolerance (its ratio to the CPG on the same "
        "configurations is shown beside it); *differs*: a CPG cell outside the tolerance (the "
        "CPG is the model, not a result to beat). A table's status lists the verdicts of its "
        "cells. A table whose body the paper's extracted text lost is judged by what the paper "
        "says about it: *holds* / *does not hold*, statement by statement. *not run*: no "
        "result file; *not compared*: a result exists but lacks the fields a comparison needs.",
        "",
        f"**Tolerance.** A success rate is reproduced when |ours - paper| <= max({TOL_PTS:g} "
        f"points, {TOL_SE:g} x the binomial standard error of our rate on our number of "
        "configurations). 3 points is about two standard errors of a ~30 % rate on a full "
        "grid (1.3 points at 1240 configurations) and the size of the verdicts' own step-size "
        "noise (`docs/results/fast_mode.md`: halving the exact step flips up to 2.5 % of "
        "them); on a quarter grid of 225 configurations two standard errors are 5.3 points at "
        "20 %, so a sub-grid result is allowed that much. Ratios to the CPG are always on the "
        "same configurations; the paper's ratio is to its own CPG (Table 2 or the table's CPG "
        "column).",
        "",
        "Today: " + summary_line(rep) + ".",
        "",
        "| paper | what | page | status | detail |",
        "|---|---|---|---|---|",
    ]
    for s in rep.sections:
        it = paper.ITEMS[s.item]
        anchor = s.item.lower().replace(".", "").replace(" ", "-")
        out.append(f"| [{s.item}](#{anchor}) | {it.title} | "
                   f"{'no anchor' if it.page is None else it.page} | **{s.status}** | "
                   f"{s.detail} |")
    out += ["", "## Headline", "",
            "The selected controllers on the three grids (the largest grid each was evaluated "
            "on; `sub2_*` is the quarter grid), against the paper's selected controllers "
            "(Table 2; Table 5 L2 = 0.5, M = 199; Table 7 L2 = 0.05, M = 199; Table 8 "
            "roughness 0). xN: ratio to the CPG on the same configurations.", ""]
    out += rep.headline
    out += ["", f"![headline]({figures_link}/headline.png)", ""]
    for s in rep.sections:
        it = paper.ITEMS[s.item]
        page = "" if it.page is None else f", p. {it.page}"
        out += [f"## {s.item}", "", f"*{it.title}* (paper: {it.where}{page}). "
                f"**Status: {s.status}** ({s.detail}).", ""]  # fmt: skip
        out += s.lines
        out.append("")
    if rep.extra:
        out += ["## Beyond the paper: reinforcement learning", "", *rep.extra]
    text = "\n".join(out)
    return re.sub(r"\n{3,}", "\n\n", text).rstrip("\n") + "\n"


def summary_line(rep: Report) -> str:
    """How many cells have each verdict, statements hold or not, and items are not run."""
    cells = {v: sum(s.tally.get(v, 0) for s in rep.sections) for v in CELL_VERDICTS}
    stmts = {v: sum(s.tally.get(v, 0) for s in rep.sections) for v in (HOLDS, DOES_NOT_HOLD)}
    items = {v: sum(s.status == v for s in rep.sections) for v in (NOT_RUN, NOT_COMPARED)}
    parts = [f"cells: {', '.join(f'{n} {v}' for v, n in cells.items())}",
             f"the paper's statements: {stmts[HOLDS]} hold, {stmts[DOES_NOT_HOLD]} do not hold",
             f"items: {items[NOT_RUN]} not run, {items[NOT_COMPARED]} not compared"]
    return "; ".join(parts)


def readme_block(rep: Report, report_link: str) -> str:
    """The README's generated results block (between the markers)."""
    return "\n".join([
        BEGIN,
        "<!-- generated by `biped-mj report --readme README.md`; do not edit by hand -->",
        "",
        "The selected controllers against the paper's (largest grid each was evaluated on; "
        "`sub2_*` = quarter grid; xN = ratio to the CPG on the same configurations). Every "
        f"table and figure of the paper, with protocols and statuses: [{report_link}]"
        f"({report_link}).",
        "",
        *rep.headline,
        "",
        "Status of the paper's items: " + ", ".join(
            f"{s.item} {s.status}" for s in rep.sections) + ".",
        END,
    ])  # fmt: skip


def replace_block(text: str, block: str, name: str = "README") -> str:
    """``text`` with the part between the markers (inclusive) replaced by ``block``."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < 0 or j < i:
        raise BipedError(f"{name} has no {BEGIN} ... {END} block (add the two markers where "
                         "the generated results belong)")  # fmt: skip
    return text[:i] + block + text[j + len(END):]


def _command(results: str | Path, out: Path) -> str:
    """The command that rebuilds the report, from the repository root: the results folder and
    the report as :func:`biped_mj.files.shown_path` names them (``--out`` when it is not the
    default ``docs/report.md``; ``OUT`` when the report lies outside the repository)."""
    from biped_mj.files import repository_root, shown_path

    cmd = f"biped-mj report --results {shown_path(results)}"
    root = repository_root()
    inside = root is not None and Path(out).resolve().is_relative_to(root)
    shown_out = shown_path(out) if inside else "OUT"
    if shown_out == "docs/report.md":
        return cmd
    return f"{cmd} --out {shown_out}"


def write(results: str | Path, out: str | Path, figures: str | Path | None = None,
          readme: str | Path | None = None,
          docs: list[str | Path] = ()) -> dict[str, Any]:  # fmt: skip
    """Build the report and write it, its figures (and the README block, and the generated
    blocks of ``docs``: :mod:`biped_mj.reporting.blocks`), atomically.

    Returns {"report": path, "figures": [paths], "readme": path or None, "docs": [paths],
    "status": {...}}.
    """
    from biped_mj.files import atomic_write_text, shown_path
    from biped_mj.reporting.blocks import render_file

    out = Path(out)
    figures = Path(figures) if figures is not None else out.parent / "figures" / "report"
    link = Path(os.path.relpath(figures, out.parent)).as_posix()
    rep = build(results, figures, link, shown_path(results))
    src = Sources(results, shown_path(results))
    new_docs = [(Path(d), render_file(d, src)[1]) for d in docs]
    text = markdown(rep, _command(results, out), link)
    new_readme = None
    if readme is not None:
        readme = Path(readme)
        if not readme.is_file():
            raise BipedError(f"README {readme} does not exist")
        rlink = Path(os.path.relpath(out, readme.parent)).as_posix()
        new_readme = replace_block(readme.read_text(), readme_block(rep, rlink), str(readme))
    figures.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, draw in sorted(rep.figures.items()):
        draw(figures / name)
        paths.append(str(figures / name))
    atomic_write_text(out, text)
    if new_readme is not None:
        atomic_write_text(readme, new_readme)
    for d, body in new_docs:
        atomic_write_text(d, body)
    return {"report": str(out), "figures": paths, "readme": None if readme is None else
            str(readme), "docs": [str(d) for d, _ in new_docs],
            "status": rep.status()}  # fmt: skip


def check(results: str | Path, out: str | Path, figures: str | Path | None = None,
          readme: str | Path | None = None,
          docs: list[str | Path] = ()) -> list[str]:  # fmt: skip
    """What a fresh build would change: the report, its figures, the README block, the
    generated blocks of ``docs`` (empty list: up to date). Builds into a temporary folder;
    writes nothing in place."""
    import tempfile

    from biped_mj.files import shown_path
    from biped_mj.reporting.blocks import render_file

    out = Path(out)
    figures = Path(figures) if figures is not None else out.parent / "figures" / "report"
    link = Path(os.path.relpath(figures, out.parent)).as_posix()
    stale = []
    rep = build(results, figures, link, shown_path(results))
    src = Sources(results, shown_path(results))
    for d in docs:
        old, new = render_file(d, src)
        if old != new:
            stale.append(str(d))
    if not out.is_file() or out.read_text() != markdown(rep, _command(results, out), link):
        stale.append(str(out))
    with tempfile.TemporaryDirectory() as tmp:
        for name, draw in sorted(rep.figures.items()):
            draw(Path(tmp) / name)
            old = figures / name
            if not old.is_file() or old.read_bytes() != (Path(tmp) / name).read_bytes():
                stale.append(str(old))
    if readme is not None:
        readme = Path(readme)
        if not readme.is_file():
            raise BipedError(f"README {readme} does not exist")
        text = readme.read_text()
        rlink = Path(os.path.relpath(out, readme.parent)).as_posix()
        if replace_block(text, readme_block(rep, rlink), str(readme)) != text:
            stale.append(str(readme))
    return stale


