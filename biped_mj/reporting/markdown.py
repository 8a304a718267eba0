"""Every Markdown table of the project's results: the per-table ``.md`` files and the report's.

Each renderer takes the rows of a result document (the JSON it is written beside, or the
report's measurements) and returns text; it reads no file and runs nothing, so a table's
``.md`` always says what its rows say:

* :func:`robustness_table`: Tables 6 and 8, 9, 10 (``biped-mj robustness``'s summary);
* :func:`results_table`: selected runs beside the CPG (``biped-mj results``);
* :func:`readings_table`: the CPG under each terrain reading (``biped-mj terrain-readings``);
* :func:`table11` and :func:`table12`: COG/ZMP shares and the return map's eigenvalues
  (``biped-mj stability-table``);
* :func:`compared_table` and :func:`rows_table`: the report's section tables.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from biped_mj.experiments.robustness import TableSpec
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import CONTROLLERS, NAMES, Measured, close, fmt_cond, matches
from biped_mj.reporting.verdicts import Compared, paper_cpg

#: the paper's grids, in its column order
PAPER_GRIDS = SPLITS


def pct_text(v: float | None) -> str:
    """A percentage as a table cell ('' for none)."""
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f} %"


def compared_table(cmp: list[Compared], extra: list[Measured] = ()) -> list[str]:
    """Rows: paper cell | ours | CPG same configs | ratio | paper ratio | delta | tol | ok."""
    lines = ["| controller | grid | condition | ours | CPG, same configurations | ratio to CPG "
             "| paper | paper's ratio to its CPG | difference | tolerance | within |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for c in cmp:
        m = c.ours
        cond = fmt_cond(dict(c.cell.condition))
        pcpg = paper_cpg(c.cell)
        pratio = "" if c.cell.controller == "cpg" or not pcpg else f"{c.cell.pct / pcpg:.2f}"
        if m is None:
            lines.append(f"| {NAMES.get(c.cell.controller, c.cell.controller)} | "
                         f"{c.cell.split} | {cond} | not run | | | {c.cell.pct:g} % | "
                         f"{pratio} | | | |")  # fmt: skip
            continue
        ours_cond = fmt_cond(m.cond())
        differ = [k for k, v in c.cell.condition if not close(m.cond().get(k), v)]
        if differ:
            ours_cond += f" (paper: {cond})"
        lines.append(
            f"| {NAMES.get(m.controller, m.controller)} | {m.grid} | {ours_cond} | {m.count()}"
            f"{'' if m.spread is None else f' (+/- {m.spread:.2f})'} | "
            f"{cpg_cell(m)} | {ratio_text(m)} | {c.cell.pct:g} % | {pratio} | "
            f"{c.delta:+.2f} pts | {c.tol:.2f} | {'yes' if c.within else '**no**'} |")
    for m in extra:
        cell = next((c.cell for c in cmp if matches(c.cell, m)), None)
        what = ("(no paper cell)" if cell is None else
                f"{cell.pct:g} % (another variant of this cell; not judged)")
        lines.append(f"| {NAMES.get(m.controller, m.controller)} | {m.grid} | "
                     f"{fmt_cond(m.cond())} | {m.count()} | {cpg_cell(m)} | {ratio_text(m)} | "
                     f"{what} | | | | |")  # fmt: skip
    return lines


def cpg_cell(m: Measured) -> str:
    """The CPG's walks on a measurement's configurations, as a table cell."""
    if m.controller == "cpg":
        return ""
    if m.cpg_walks is not None and m.configs:
        return f"{m.cpg_walks}/{m.configs} ({100 * m.cpg_walks / m.configs:.2f} %)"
    return "not in the results"


def ratio_text(m: Measured) -> str:
    """A measurement's ratio to the CPG on the same configurations, as a table cell."""
    return "" if m.cpg_ratio is None else f"{m.cpg_ratio:.2f}"


def rows_table(ms: list[Measured]) -> list[str]:
    """Measurements with their CPG on the same configurations (a claims-judged table's rows)."""
    if not ms:
        return []
    out = ["| controller | grid | condition | success | CPG, same configurations | ratio |",
           "|---|---|---|---|---|---|"]
    for m in sorted(ms, key=lambda m: (m.controller, str(m.split), fmt_cond(m.cond()))):
        out.append(f"| {NAMES.get(m.controller, m.controller)} | {m.grid} | "
                   f"{fmt_cond(m.cond())} | {m.count()} | {cpg_cell(m)} | {ratio_text(m)} |")
    return out


def results_table(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`biped_mj.reporting.results.summarise_run` as one Markdown table."""
    head = ("| run | L2 | M | epoch | set | walks | CPG, same configs | ratio | network only / "
            "CPG only | MSE | paper | paper ratio |\n|---|---|---|---|---|---|---|---|---|---|"
            "---|---|\n")  # fmt: skip

    def f(v, fmt):
        return "" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    body = "".join(
        f"| {r['run']}{'' if not r.get('curriculum') else ' (horizon ' + r['curriculum'] + ')'}"
        f" | {f(r['l2'], 'g')} | {f(r['batch_size'], 'd')} | {r['epoch']} | "
        f"{r['set']} | {r['walks']}/{r['n']} ({100 * r['rate']:.2f} %) | "
        f"{r['cpg_walks']}/{r['n']} ({100 * r['cpg_rate']:.2f} %) | {r['ratio']:.2f} | "
        f"{r['only_net']} / {r['only_cpg']} | {f(r['mse'], '.3g')} | "
        f"{'' if r['paper'] is None else format(r['paper'], '.2f') + ' %'} | "
        f"{f(r['paper_ratio'], '.2f')} |\n"
        for r in rows
    )
    return head + body


def _level_text(axis: str, cond: dict[str, Any]) -> str:
    v = cond[axis]
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:g}"


def robustness_table(doc: dict[str, Any], spec: TableSpec,
                     notes: Sequence[str] = ()) -> str:  # fmt: skip
    """The table as Markdown: per level and grid, ours (mean +- spread, walks/configs) and the
    paper's number for each controller, and each network's ratio to the CPG."""
    rows = doc["rows"]
    paper = doc["paper"]
    ctrls = [c for c in CONTROLLERS if any(r["controller"] == c for r in rows)]
    ctrls += sorted({r["controller"] for r in rows} - set(ctrls))
    by = {(r["controller"], r["grid"], _level_text(spec.axis, r["condition"])): r for r in rows}
    levels = sorted({_level_text(spec.axis, r["condition"]) for r in rows},
                    key=lambda t: (len(t) if t.startswith("[") else 0, t if t.startswith("[")
                                   else float(t)))  # fmt: skip
    grids = sorted({r["grid"] for r in rows}, key=lambda g: [
        i for i, b in enumerate(PAPER_GRIDS) if g.endswith(b)] or [9])  # fmt: skip
    p = doc["protocol"]
    out = [f"# {spec.title}", "",
           f"Physics: {p['physics']}; {p['seconds']} s per run; grids {', '.join(p['grids'])}; "
           f"terrain seeds {p['seeds']}. Command: `{doc['command']}`.", "",
           "Each cell: ours, success % (mean over seeds +- sample std, walks / configurations), "
           "then the paper's % on the full grid in brackets; `x` = ratio to the CPG on the "
           "same configurations, condition and seeds.", ""]  # fmt: skip
    out += [f"- {n}" for n in notes] + ([""] if notes else [])
    head = f"| {spec.axis} | grid | " + " | ".join(ctrls) + " |"
    out += [head, "|" + "---|" * (2 + len(ctrls))]
    for lv in levels:
        for g in grids:
            if not any((c, g, lv) in by for c in ctrls):
                continue  # a grid not run at this level (the paper's numbers are in the JSON)
            cells = []
            for c in ctrls:
                r = by.get((c, g, lv))
                base = g.rpartition("_")[2]
                key = "limit" if spec.axis == "torque_limit" else lv
                pv = ((paper.get(c) or {}).get(base) or {}).get(key)
                ptxt = f" [{pv:g}]" if isinstance(pv, int | float) else ""
                if r is None:
                    cells.append("-" + ptxt)
                    continue
                sp = f" +- {r['spread_pct']:.1f}" if "spread_pct" in r else ""
                w = r["walks"]
                wt = f"{w:.1f}" if isinstance(w, float) and not float(w).is_integer() else f"{w:g}"
                ratio = f", x{r['cpg_ratio']:.2f}" if r["cpg_ratio"] is not None and c != "cpg" \
                    else ""  # fmt: skip
                cells.append(f"{r['success_pct']:.2f}{sp} ({wt}/{r['configs']}{ratio}){ptxt}")
            out.append(f"| {lv} | {g} | " + " | ".join(cells) + " |")
    if spec.axis == "torque_limit":  # the paper's columns, ours or not
        cols = [k for k, v in paper.items() if isinstance(v, dict) and "train" in v]
        out += ["", "The paper's Table 10 (full grids, train / val / test %): " + "; ".join(
            f"{k} " + " / ".join(f"{paper[k][g]['limit']:g}" for g in PAPER_GRIDS if g in paper[k])
            for k in cols) + "."]  # fmt: skip
    conf = doc.get("confirmation") or []
    if conf:
        out += ["", "## Confirmation in another physics mode", "",
                "| controller | grid (cells compared) | condition | seed | configs | walks | "
                "verdict agreement |",
                "|---|---|---|---|---|---|---|"]  # fmt: skip
        for c in conf:
            walks = ", ".join(f"{k} {v}" for k, v in c["walks"].items())
            out.append(f"| {c['controller']} | {c['grid']} vs {c['compared_with']} | "
                       f"{json.dumps(c['condition'])} | "
                       f"{c['seed']} | {c['configs']} | {walks} | "
                       f"{c['verdict_agreement_pct']:.1f} % |")  # fmt: skip
    return "\n".join(out) + "\n"


def readings_table(doc: dict[str, Any]) -> str:
    """:func:`biped_mj.reporting.robustness.reading_curves` as a Markdown table: one row per
    roughness, one column per reading (walks, ratio to flat ground, walks lost / gained), the
    paper's ratio last."""
    rows = doc["rows"]
    keys = sorted({(r["reading"], r["contact"]) for r in rows})
    levels = sorted({r["roughness"] for r in rows})
    by = {(r["reading"], r["contact"], r["roughness"]): r for r in rows if r["seed"] == 0}
    f = doc["flat"]
    out = ["# The CPG on rough terrain under each terrain reading", "",
           f"Flat ground: {f['walks']}/{f['configs']} walk ({f['file']}; physics "
           f"{(f.get('physics') or {}).get('mode', '?')}). Each cell: walks, ratio to flat "
           "ground, verdicts flipped against flat ground (-lost / +gained). Paper: its CPG's "
           "training-grid success at that multiplier / its 32.1 % on level ground (Table 6).",
           "", "| roughness (m) | " + " | ".join(f"{a} / {b}" for a, b in keys)
           + " | paper ratio |", "|---|" + "---|" * (len(keys) + 1)]  # fmt: skip
    for lv in levels:
        cells = []
        for a, b in keys:
            r = by.get((a, b, lv))
            cells.append("-" if r is None else f"{r['walks']} (x{r['ratio_to_flat']:.2f}; "
                         f"-{r['lost']} +{r['gained']})")  # fmt: skip
        pr = next((r["paper_ratio"] for r in rows if r["roughness"] == lv
                   and r["paper_ratio"] is not None), None)  # fmt: skip
        out.append(f"| {lv:g} | " + " | ".join(cells) + f" | {'-' if pr is None else pr} |")
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------------- Tables 11 and 12


def _share(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


def table11(doc: dict[str, Any]) -> str:
    """Table 11 (:func:`biped_mj.reporting.stability.table11`'s document): per controller and
    grid the share of walking time the COG and the ZMP (three estimates) and the COP lie
    between the feet, with the protocol and the paper's statements."""
    protocol, paper = doc["protocol"], doc["paper"]
    lines = ["# Table 11: share of walking time the COG and the ZMP lie between the feet\n",
             "| controller | grid | walks | COG | ZMP (1e-4 s accel.) | ZMP (forces) | "
             "ZMP (100 Hz accel.) | COP (ground forces only) | mean abs ZMP accel. - "
             "forces (mm) |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in doc["rows"]:
        sh, ag = r["shares"], r["agreement"]
        mm = ag.get("zmp_vs_forces_m")
        lines.append(f"| {r['controller']} | {r['grid']} | {r['walks']} / {r['n']} | "
                     f"{_share(sh['cog'])} | {_share(sh['zmp'])} | {_share(sh['zmp_forces'])} | "
                     f"{_share(sh['zmp_100hz'])} | {_share(sh['cop'])} | "
                     f"{'-' if mm is None else f'{1e3 * mm:.2f}'} |")  # fmt: skip
    lines += ["", f"Protocol: grids {', '.join(protocol['grids'])}; physics "
              f"{', '.join(p['mode'] for p in protocol['physics'])}; "
              f"{', '.join(str(s) for s in protocol['seconds'])} s per walk. {protocol['note']}",
              "", "Paper (Section 4.6): " + "; ".join(paper["statements"]) + ". Its numbers: "
              + paper["numbers"] + "."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _float(v: float | None) -> float:
    """A number of a table document (JSON stores NaN as null)."""
    return math.nan if v is None else float(v)


def _eigenvalue(z: Sequence[float]) -> str:
    re_, im = z
    return f"{re_:.4f}" if abs(im) < 5e-5 else f"{re_:.4f} {'+' if im >= 0 else '-'} {abs(im):.4f}i"


def table12(doc: dict[str, Any]) -> str:
    """Table 12 (:func:`biped_mj.reporting.stability.table12`'s document): per controller the
    settled limit cycle, the return map's eigenvalues and moduli, their sensitivity to the
    finite-difference step, the apex jitter and the decay of a direct simulation."""
    protocol, paper = doc["protocol"], doc["paper"]
    lines = ["# Table 12: eigenvalues of the apex return map's Jacobian\n",
             "| controller | u0 | ramp | settled (strides) | residual max abs S(h*) - h* | "
             "eigenvalues (median delta) | moduli | largest modulus for each delta | apex "
             "jitter | direct simulation decay per stride |",
             "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for row in doc["rows"]:
        sens = row["largest_modulus_per_delta"]
        st = f"yes ({row['strides']})" if row["settled"] else f"no ({row['apexes']} apexes)"
        per = row["period_apexes"]
        name = row["controller"] + (f" ({per}-apex return)" if per > 1 else "") + (
            " (left-thigh section)" if row["section_leg"] != "right" else "")
        lines.append(f"| {name} | {row['u0']:.3g} | {row['ramp_deg']:g} | {st} | "
                     f"{row['fixed_point_residual_norm']:.2e} | "
                     f"{'; '.join(_eigenvalue(z) for z in row['eigenvalues'])} | "
                     f"{', '.join(f'{m:.4f}' for m in row['moduli'])} | "
                     f"{', '.join(f'{k}: {v:.4f}' for k, v in sens.items())} | "
                     f"{_float(row['jitter']):.1e} | "
                     f"{_float(row['validation_decay_per_stride']):.4f} |")
    lines += ["", f"Protocol: {protocol['section']['definition']}; physics "
              f"{protocol['physics'][0]['mode']}. {protocol['note']}", "",
              "Paper (Section 4.6, " + paper["case"] + "): " + "; ".join(paper["statements"])
              + ". Its numbers: " + paper["numbers"] + "."]  # fmt: skip
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------- training seeds


def _seed_cell(g: dict[str, Any] | None) -> str:
    if g is None:
        return "-"
    ratio = "" if g.get("ratio") is None else f", x{g['ratio']:.2f}"
    return f"{g['walks']}/{g['n']} ({g['pct']:.2f} %{ratio})"


def _spread(st: dict[str, Any], what: str) -> str:
    sd = st.get(f"sd_{what}")
    unit = " %" if what == "pct" else ""
    prefix = "" if what == "pct" else "x"
    mean = st.get(f"mean_{what}")
    if mean is None:
        return "-"
    return f"{prefix}{mean:.2f}{'' if sd is None else f' +- {sd:.2f}'}{unit}"


def seeds_table(doc: dict[str, Any]) -> str:
    """:func:`biped_mj.reporting.seeds.summarise`'s document: per shipped network its seeds on
    the full grids (fast mode), their mean +- sample standard deviation and range, the paper's
    number and whether it lies below the seed minimum; warnings; continued runs."""
    modes = sorted({g.get("cpg_physics") for net in doc["networks"].values()
                    for x in net["seeds"] for g in x["grids"].values() if g.get("cpg_physics")})
    cpg_mode = " and ".join(f"the {m} mode" for m in modes) or "none found"
    out = ["# Training seeds: each shipped network beside the same protocol's other seeds", "",
           "Each shipped network is seed 0 of its protocol; the other seeds were trained with the "
           "same command and protocol (`train/seeds.sh`), selected the same way (most walks on "
           "`sub2_val`, fast mode), and every selected network was evaluated on the three full "
           "grids in the fast mode. Cells: walks / configurations (success, xN = ratio to the "
           f"CPG on the same configurations; the CPG's verdicts: {cpg_mode}). The paper's number "
           "is its selected controller's (Tables 5, 7, 8).", ""]  # fmt: skip
    for name, net in doc["networks"].items():
        ctrl = net["controller"]
        out += [f"## {NAMES.get(ctrl, ctrl)} (`checkpoints/{name}.pt`)", "",
                f"Protocol: {net['protocol']}.", "",
                "| seed | selected epoch | sub2_val walks | " + " | ".join(SPLITS) + " |",
                "|---|---|---|" + "---|" * len(SPLITS)]  # fmt: skip
        for x in net["seeds"]:
            sel = x["selection"]
            walks = ("-" if sel.get("sub2_val_walks") is None else
                     f"{sel['sub2_val_walks']}/{sel['sub2_val_n']}")
            label = f"{x['seed']} (shipped)" if x["shipped"] else str(x["seed"])
            out.append(f"| {label} | {sel.get('epoch', '-')} | {walks} | "
                       + " | ".join(_seed_cell(x["grids"].get(s)) for s in SPLITS) + " |")
        st = net["stats"]
        if len(net["seeds"]) < 2:
            out += ["", "Only the shipped seed: the other seeds of this protocol were not run "
                    "(see `train/seeds.sh` for their cost), so this network has no spread "
                    "yet."]  # fmt: skip
        elif st:
            out.append("| mean +- sd | | | " + " | ".join(
                "-" if s not in st else f"{_spread(st[s], 'pct')}, {_spread(st[s], 'ratio')}"
                for s in SPLITS) + " |")
            out.append("| min - max | | | " + " | ".join(
                "-" if s not in st else f"{st[s]['min_pct']:.2f} - {st[s]['max_pct']:.2f} %"
                + ("" if st[s].get("min_ratio") is None else
                   f", x{st[s]['min_ratio']:.2f} - {st[s]['max_ratio']:.2f}")
                for s in SPLITS) + " |")  # fmt: skip
            out.append("| paper | | | " + " | ".join(
                "-" if s not in st else f"{st[s]['paper_pct']:g} %, x{st[s]['paper_ratio']:.2f}"
                for s in SPLITS) + " |")  # fmt: skip
            out.append("| paper below the seed minimum | | | " + " | ".join(
                "-" if s not in st else
                f"{'yes' if st[s]['paper_below_min_pct'] else '**no**'} (success), "
                + ({True: "yes", False: "**no**", None: "-"}[st[s].get("paper_below_min_ratio")])
                + " (ratio)" for s in SPLITS) + " |")  # fmt: skip
        out.append("")
        if net["warnings"]:
            out += [f"- {w}." for w in net["warnings"]] + [""]
    if doc.get("continued"):
        out += ["## Longer training", "",
                "A seed's run continued to the paper's 4000 epochs and selected the same way over "
                "all its checkpoints (its first 2600 epochs are the seed's run).", "",
                "| run | selected epoch | sub2_val walks | " + " | ".join(SPLITS) + " |",
                "|---|---|---|" + "---|" * len(SPLITS)]  # fmt: skip
        for c in doc["continued"]:
            sel = c["selection"]
            walks = ("-" if sel.get("sub2_val_walks") is None else
                     f"{sel['sub2_val_walks']}/{sel['sub2_val_n']}")
            out.append(f"| position seed {c['seed']}, {c['epochs']} epochs | "
                       f"{sel.get('epoch', '-')} | {walks} | "
                       + " | ".join(_seed_cell(c["grids"].get(s)) for s in SPLITS) + " |")
        out.append("")
    out.append(f"Command: `{doc.get('command', '')}`.")
    return "\n".join(out) + "\n"


def limit_readings_table(doc: dict[str, Any]) -> str:
    """:func:`biped_mj.reporting.robustness.limit_readings_table`: the CPG under each reading
    of Table 10's limit beside the paper's CPG column, best first."""
    grids = ["train", "val", "test"]
    p = doc["paper_cpg"]
    flat = doc.get("flat") or {}
    out = ["# Table 10: which reading of the torque limit is the paper's", "",
           "The paper limits every joint torque to \"25 % of the highest joint torques "
           "generated\" (sec. 4.5). Each row is one reading of that phrase (`biped-mj "
           "torque-limits --readings`: the CPG's generated torques on every configuration of the "
           f"training grid, {doc.get('physics_peaks', {}).get('mode', '?')} mode): which "
           "patterns (all, a failed run up to its fall; or the successful ones, the data "
           "set's), which statistic (the peak, the peak after the first second, a percentile), "
           "at which rate (the physics rate or the decimated 100 Hz data set), and one limit per "
           "joint or one for all. The CPG then runs under each on the full grids; the paper's "
           f"CPG column is {p['train']:g} / {p['val']:g} / {p['test']:g} %. Sorted by the root "
           "mean square of the three differences.", ""]  # fmt: skip
    if flat:
        out += ["Without a limit the same CPG walks " + ", ".join(
            f"{v['walks']}/{v['configs']} ({100 * v['walks'] / v['configs']:.2f} %) on {g}"
            for g, v in flat.items()) + "; *kept*: the share of those walks it keeps.", ""]
    out += ["| reading | limits Tr1..Tr6 (N m) | " + " | ".join(grids)
            + " | RMS difference (pts) |", "|---|---|" + "---|" * len(grids) + "---|"]
    for r in doc["rows"]:
        cells = []
        for g in grids:
            v = r["grids"].get(g)
            if v is None:
                cells.append("-")
                continue
            share = v.get("kept_of_flat")
            kept = "" if share is None else f", kept {100 * share:.0f} %"
            cells.append(f"{v['walks']}/{v['configs']} ({v['pct']:.2f} %, "
                         f"{v['diff_pts']:+.2f}{kept})")  # fmt: skip
        lim = ", ".join(f"{x:.1f}" for x in r["limits"])
        rms = "-" if r["rms_pts"] is None else f"{r['rms_pts']:.2f}"
        out.append(f"| {r['name']} | {lim} | " + " | ".join(cells) + f" | {rms} |")
    out.append("")
    out.append(f"Command: `{doc.get('command', '')}`.")
    return "\n".join(out) + "\n"
