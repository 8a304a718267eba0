"""The paper's statements about its tables, each checked on our rows by one registered function.

Where the paper's extracted text lost a table's body (Tables 3, 4, 9, 11, 12, 13, Remark 1,
Fig. 10), the report judges the table by what the paper says about it: each
:class:`~biped_mj.reporting.paper.Claim` has a ``key``, and :data:`CLAIMS` maps that key to
the function that checks it. A check takes the section's context (``measured``: the rows as
:class:`~biped_mj.reporting.sources.Measured`; ``rows``: the raw JSON rows; ``selections``,
``fig10``, ``wide``, ``taga``: what a particular statement needs) and returns (verdict,
evidence): True (holds), False (does not hold) or None (our rows lack what it needs).

A new statement is one :func:`claim`-decorated function here and a ``Claim`` with its key in
:mod:`biped_mj.reporting.paper`; ``tests/test_report.py`` checks that every claim of the paper
has a check and every check a claim.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

from biped_mj.reporting import paper
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import (
    CONTROLLERS,
    NAMES,
    Measured,
    best,
    close,
    moduli,
    split_of,
)
from biped_mj.reporting.verdicts import DOES_NOT_HOLD, HOLDS, NOT_COMPARED, tolerance_pts

Verdict = tuple[bool | None, str]
ClaimCheck = Callable[[dict[str, Any]], Verdict]

#: the check of each of the paper's statements, by its :attr:`paper.Claim.key`
CLAIMS: dict[str, ClaimCheck] = {}


def claim(*keys: str) -> Callable[[Callable[..., Verdict]], Callable[..., Verdict]]:
    """Register a check for the statements ``keys``; with several keys the function takes
    ``(ctx, key)``, with one ``(ctx)``."""

    def register(fn: Callable[..., Verdict]) -> Callable[..., Verdict]:
        for key in keys:
            if key in CLAIMS:
                raise ValueError(f"claim {key!r} has two checks")
            CLAIMS[key] = fn if len(keys) == 1 else (lambda ctx, fn=fn, key=key: fn(ctx, key))
        return fn

    return register


def check(ctx: dict[str, Any], key: str) -> Verdict:
    """Evaluate one of the paper's statements on our rows."""
    fn = CLAIMS.get(key)
    return (None, "no checker") if fn is None else fn(ctx)


def claims_status(item: paper.Item, ctx: dict[str, Any]) -> tuple[str, str, list]:
    """(status, detail, [(claim, verdict, evidence)]) of an item judged by its claims: *holds*
    when every statement we could check holds, *does not hold* when one does not."""
    results = [(c, *check(ctx, c.key)) for c in item.claims]
    checked = [r for r in results if r[1] is not None]
    if not checked:
        return NOT_COMPARED, "our rows lack the fields the paper's statements need", results
    bad = [r for r in checked if not r[1]]
    part = "" if len(checked) == len(results) else f" ({len(checked)} of {len(results)} checked)"
    if bad:
        return DOES_NOT_HOLD, (f"{len(bad)} of {len(checked)} of the paper's statements do not "
                               f"hold{part}: {bad[0][0].text}"), results  # fmt: skip
    return HOLDS, f"the paper's statements hold{part}", results


# ------------------------------------------------------------------------------ helpers


def _by(ms: list[Measured], *keys: str) -> dict[tuple, dict[str, Measured]]:
    """{(split, condition values...): {controller: best measurement}}."""
    groups: dict[tuple, dict[str, list[Measured]]] = {}
    for m in ms:
        k = (m.split,) + tuple(str(m.cond().get(x)) for x in keys)
        groups.setdefault(k, {}).setdefault(m.controller, []).append(m)
    return {k: {c: best(v) for c, v in g.items()} for k, g in sorted(groups.items(),
                                                                       key=lambda kv: str(kv[0]))}


def _all(tests: list[tuple[bool, str]], none_msg: str) -> tuple[bool | None, str]:
    if not tests:
        return None, none_msg
    bad = [t for ok, t in tests if not ok]
    if bad:
        return False, "; ".join(bad[:4]) + (f" (and {len(bad) - 4} more)" if len(bad) > 4
                                             else "")  # fmt: skip
    return True, f"holds in all {len(tests)} comparisons"


def _nn_vs_cpg(ms: list[Measured], keys: tuple[str, ...]) -> tuple[bool | None, str]:
    tests = []
    for k, g in _by(ms, *keys).items():
        if "cpg" not in g:
            continue
        for c in ("torque", "nn+pid", "nn+nn"):
            if c in g:
                tests.append((g[c].pct > g["cpg"].pct, f"{NAMES[c]} {g[c].pct:.2f} vs CPG "
                              f"{g['cpg'].pct:.2f} % ({', '.join(map(str, k))})"))  # fmt: skip
    return _all(tests, "needs the CPG and a network on the same grid")


def _best_of(ms: list[Measured], keys, winner: str, splits: tuple[str, ...],
             higher: bool = True) -> tuple[bool | None, str]:  # fmt: skip
    tests = []
    for k, g in _by(ms, *keys).items():
        nns = {c: m for c, m in g.items() if c in ("torque", "nn+pid", "nn+nn")}
        if k[0] not in splits or winner not in nns or len(nns) < 2:
            continue
        others = [m.pct for c, m in nns.items() if c != winner]
        ok = nns[winner].pct >= max(others) if higher else nns[winner].pct <= min(others)
        tests.append((ok, f"{NAMES[winner]} {nns[winner].pct:.2f} % vs others "
                      f"{', '.join(f'{v:.2f}' for v in others)} % ({', '.join(map(str, k))})"))
    return _all(tests, f"needs {NAMES[winner]} and another network on the same grid")


def _ident(m: Measured) -> str:
    c = m.cond()
    return str(c.get("configuration", c.get("architecture", c.get("arch", "?"))))


def _is_c1(ident: str) -> bool:
    return re.fullmatch(r"(c|#|configuration\s*#?)?\s*1", ident.strip().lower()) is not None


def _shares(rows: list[dict[str, Any]], key: str) -> dict[tuple[str, str], float]:
    out = {}
    for r in rows:
        if r.get(key) is not None and r.get("controller"):
            out[(str(split_of(str(r.get("grid", ""))) or r.get("grid")),
                 str(r["controller"]))] = float(r[key])  # fmt: skip
    return out


# ------------------------------------------------------------------ Table 3 (architectures)


@claim("t3_c1_best_test")
def _t3_c1_best_test(ctx: dict[str, Any]) -> Verdict:
    test = [m for m in ctx.get("measured", []) if m.split == "test"]
    if not test or not any(_is_c1(_ident(m)) for m in test):
        return None, "needs test-grid rows with a configuration 1"
    top = max(test, key=lambda m: m.pct)
    return _is_c1(_ident(top)), f"best on test: {_ident(top)} ({top.pct:.2f} %)"


@claim("t3_c1_worst_test_mse")
def _t3_c1_worst_test_mse(ctx: dict[str, Any]) -> Verdict:
    mse = [(r.get("mse", r.get("approximation_error")), r) for r in ctx.get("rows", [])
           if split_of(str(r.get("grid", ""))) == "test"]  # fmt: skip
    mse = [(float(v), r) for v, r in mse if v is not None]
    if not mse:
        return None, "needs test-grid rows with an 'mse'"
    v, r = max(mse, key=lambda t: t[0])
    cond = r.get("condition") or {}
    ident = str(next((v for v in (cond.get("configuration"), cond.get("architecture"),
                                  r.get("configuration"), r.get("architecture"))
                      if v is not None), None))  # fmt: skip
    return _is_c1(ident), f"largest test MSE: {ident} ({v:.3g})"


# ------------------------------------------------------------------ Table 4 (replacements)


def _replacements(ctx: dict[str, Any]) -> list:
    sels = [s for s in ctx.get("selections", []) if s.scenario == "pid"]
    if len(sels) < 2 or not any(s.condition.get("architecture") == "c1" for s in sels):
        return []
    return sels


@claim("t4_lstm_lowest_error")
def _t4_lstm_lowest_error(ctx: dict[str, Any]) -> Verdict:
    # several runs of one architecture (e.g. c1 at two M): its best run speaks for it
    sels = _replacements(ctx)
    if not sels:
        return None, "needs the c1 and a feed-forward replacement record"
    if any(s.record.get("val_loss") is None for s in sels):
        return None, "a record has no val_loss"
    vals: dict[str, float] = {}
    for s in sels:
        a = s.condition["architecture"]
        vals[a] = min(vals.get(a, math.inf), float(s.record["val_loss"]))
    low = min(vals, key=lambda a: vals[a])
    return low == "c1", "val loss " + ", ".join(f"{a} {v:.3g}" for a, v in sorted(vals.items()))


@claim("t4_lstm_walks_most")
def _t4_lstm_walks_most(ctx: dict[str, Any]) -> Verdict:
    sels = _replacements(ctx)
    if not sels:
        return None, "needs the c1 and a feed-forward replacement record"
    walks: dict[str, int] = {}
    for s in sels:
        a = s.condition["architecture"]
        walks[a] = max(walks.get(a, 0), s.val_walks())
    top = max(walks.values())
    return walks["c1"] == top, "walks on the selection sets " + ", ".join(
        f"{a} {w}" for a, w in sorted(walks.items()))


# ------------------------------------------------------------------ Table 9 (heavier robot)


@claim("t9_nn_beat_cpg")
def _t9_nn_beat_cpg(ctx: dict[str, Any]) -> Verdict:
    return _nn_vs_cpg(ctx.get("measured", []), ("mass_scale",))


@claim("t9_nnnn_best_train_val")
def _t9_nnnn_best_train_val(ctx: dict[str, Any]) -> Verdict:
    return _best_of(ctx.get("measured", []), ("mass_scale",), "nn+nn", ("train", "val"))


@claim("t9_nnpid_best_test")
def _t9_nnpid_best_test(ctx: dict[str, Any]) -> Verdict:
    return _best_of(ctx.get("measured", []), ("mass_scale",), "nn+pid", ("test",))


@claim("t9_torque_below_position")
def _t9_torque_below_position(ctx: dict[str, Any]) -> Verdict:
    return _best_of(ctx.get("measured", []), ("mass_scale",), "torque", SPLITS, higher=False)


# ------------------------------------------------------------------ Table 11 (COG and ZMP)


@claim("t11_cog_nn_below_cpg", "t11_cog_position_below_torque", "t11_zmp_torque_highest",
       "t11_zmp_below_cog")  # fmt: skip
def _t11(ctx: dict[str, Any], key: str) -> Verdict:
    raw = ctx.get("rows", [])
    cog, zmp = _shares(raw, "cog_share_pct"), _shares(raw, "zmp_share_pct")
    tests: list[tuple[bool, str]] = []
    splits = sorted({s for s, _ in cog} | {s for s, _ in zmp})
    for s in splits:
        if key == "t11_cog_nn_below_cpg" and (s, "cpg") in cog:
            tests += [(cog[(s, c)] < cog[(s, "cpg")], f"{s}: {NAMES[c]} {cog[(s, c)]:.1f} "
                       f"vs CPG {cog[(s, 'cpg')]:.1f} %") for c in CONTROLLERS[1:]
                      if (s, c) in cog]  # fmt: skip
        if key == "t11_cog_position_below_torque" and (s, "torque") in cog:
            tests += [(cog[(s, c)] < cog[(s, "torque")], f"{s}: {NAMES[c]} "
                       f"{cog[(s, c)]:.1f} vs torque {cog[(s, 'torque')]:.1f} %")
                      for c in ("nn+pid", "nn+nn") if (s, c) in cog]  # fmt: skip
        if key == "t11_zmp_torque_highest" and (s, "torque") in zmp:
            tests += [(zmp[(s, c)] < zmp[(s, "torque")], f"{s}: {NAMES[c]} "
                       f"{zmp[(s, c)]:.1f} vs torque {zmp[(s, 'torque')]:.1f} %")
                      for c in ("nn+pid", "nn+nn") if (s, c) in zmp]  # fmt: skip
    if key == "t11_zmp_below_cog":
        tests = [(zmp[k] < cog[k], f"{k[0]} {NAMES.get(k[1], k[1])}: ZMP {zmp[k]:.1f} vs "
                  f"COG {cog[k]:.1f} %") for k in sorted(zmp) if k in cog]  # fmt: skip
    return _all(tests, "needs cog_share_pct / zmp_share_pct rows of the controllers")


# ------------------------------------------------------------------ Table 12 (eigenvalues)


def _largest_moduli(ctx: dict[str, Any]) -> tuple[dict[str, float], str]:
    mods = {str(r.get("controller")): moduli(r) for r in ctx.get("rows", [])
            if r.get("controller")}  # fmt: skip
    top = {c: max(v) for c, v in mods.items() if v}
    shown = ", ".join(f"{NAMES.get(c, c)} {v:.3f}" for c, v in sorted(top.items()))
    return top, shown


@claim("t12_inside_unit_circle")
def _t12_inside_unit_circle(ctx: dict[str, Any]) -> Verdict:
    top, shown = _largest_moduli(ctx)
    if not top:
        return None, "needs rows with eigenvalues or moduli"
    return all(v < 1 for v in top.values()), f"largest moduli: {shown}"


@claim("t12_cpg_smallest")
def _t12_cpg_smallest(ctx: dict[str, Any]) -> Verdict:
    top, shown = _largest_moduli(ctx)
    if not top:
        return None, "needs rows with eigenvalues or moduli"
    nns = {c: v for c, v in top.items() if c != "cpg"}
    if "cpg" not in top or not nns:
        return None, "needs the CPG and a network"
    return top["cpg"] < min(nns.values()), f"largest moduli: {shown}"


@claim("t12_torque_largest")
def _t12_torque_largest(ctx: dict[str, Any]) -> Verdict:
    top, shown = _largest_moduli(ctx)
    if not top:
        return None, "needs rows with eigenvalues or moduli"
    nns = {c: v for c, v in top.items() if c != "cpg"}
    if "torque" not in nns or len(nns) < 2:
        return None, "needs the torque network and another network"
    return top["torque"] >= max(nns.values()), f"largest moduli: {shown}"


# ------------------------------------------------------------------ Fig. 10 (MSE per pattern)


@claim("f10_outer_boundary")
def _f10_outer_boundary(ctx: dict[str, Any]) -> Verdict:
    shares = {k: v.get("outer_share") for k, v in ctx.get("fig10", {}).items()}
    shares = {k: v for k, v in shares.items() if v is not None}
    if not shares:
        return None, "needs per-pattern MSE with u0 and ramp"
    return all(v > 1 for v in shares.values()), "boundary / interior mean MSE: " + ", ".join(
        f"{k} x{v:.2f}" for k, v in shares.items())


# ------------------------------------------------------------------ Table 13 (the wide CPG)


@claim("t13_nn_beat_wide_cpg")
def _t13_nn_beat_wide_cpg(ctx: dict[str, Any]) -> Verdict:
    ms = ctx.get("measured", [])
    same = [m for m in ms if m.controller != "cpg" and m.cpg_walks is not None
            and m.walks is not None]  # fmt: skip
    if same:  # the CPG's walks on the network's own configurations (Table 13's rows)
        return _all([(m.walks > m.cpg_walks, f"{NAMES.get(m.controller, m.controller)} "
                      f"{m.walks} vs wide CPG {m.cpg_walks} of {m.configs} ({m.grid})")
                     for m in same], "needs network rows")  # fmt: skip
    return _nn_vs_cpg(ms, ())


@claim("t13_wide_beats_taga")
def _t13_wide_beats_taga(ctx: dict[str, Any]) -> Verdict:
    tests = []
    for s in SPLITS:
        w, t = ctx.get("wide", {}).get(s), ctx.get("taga", {}).get(s)
        if w is not None and t is not None:
            tests.append((w.pct > t.pct, f"{s}: wide {w.pct:.2f} vs Taga's {t.pct:.2f} %"))
    return _all(tests, "needs cpg_wide_* and cpg_mujoco_*")


# ------------------------------------------------------------------ Remark 1 (dropout)


@claim("r1_torque_no_gain", "r1_position_some_gain")
def _r1(ctx: dict[str, Any], key: str) -> Verdict:
    ctrl = "torque" if key == "r1_torque_no_gain" else "nn+pid"
    tests = []
    rows = [m for m in ctx.get("measured", []) if m.controller == ctrl]
    for s in SPLITS:
        base = [m for m in rows if m.split == s and close(m.cond().get("dropout", 0), 0)]
        drop = [m for m in rows if m.split == s and not close(m.cond().get("dropout", 0), 0)]
        if not base or not drop:
            continue
        b = best(base)
        if key == "r1_torque_no_gain":
            tests += [(d.pct <= b.pct + tolerance_pts(b.pct, b.configs),
                       f"{s}: dropout {d.cond().get('dropout')} {d.pct:.2f} vs none "
                       f"{b.pct:.2f} %") for d in drop]  # fmt: skip
        else:
            top = max(drop, key=lambda d: d.pct)
            tests.append((top.pct > b.pct, f"{s}: best dropout {top.pct:.2f} vs none "
                          f"{b.pct:.2f} %"))  # fmt: skip
    if key == "r1_position_some_gain" and tests:
        ok = any(t for t, _ in tests)
        return ok, "; ".join(m for _, m in tests)
    return _all(tests, f"needs {NAMES[ctrl]} rows with and without dropout on one grid")
