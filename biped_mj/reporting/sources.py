"""The result files the reports read, and the one rule for "the CPG on the same configurations".

Everything in :mod:`biped_mj.reporting` reads result files only; this module is where they
are read. :class:`Sources` opens the files under one results folder once (a grid results CSV,
a JSON record, a self-describing JSON table) and turns them into :class:`Measured` success
rates; :class:`Selection` is one ``selected_<run>.json`` with its ``selection_<run>.csv``.

**Same configurations.** A network's success means little alone: the paper reads it against
the CPG on the same configurations. A configuration is the five fields of
:class:`~biped_mj.physics.config.RunConfig` that a results row carries (u0, ramp_deg,
roughness, mass_scale, torque_limit; a blank field is its default), compared after rounding
to :data:`KEY_DIGITS` decimals (:func:`config_key`). :func:`compare` (a network's rows beside
the CPG's) and :meth:`Sources.cpg_on` (the CPG's walks on a grid's configurations) both use
it, so a rough-ground or heavier-robot cell is never matched with a CPG run of another
condition.

**Splits.** :func:`split_of` names the paper's data set a grid label belongs to
(``sub2_val`` -> ``val``).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_mj.errors import BipedError
from biped_mj.reporting.paper import SPLITS, Cell

CONTROLLERS = ("cpg", "torque", "nn+pid", "nn+nn")
NAMES = {"cpg": "CPG", "torque": "torque NN", "nn+pid": "NN + PID", "nn+nn": "NN + NN"}


DEFAULTS = {"roughness": 0.0, "mass_scale": 1.0}
ALIASES = {"L2": "l2", "batch_size": "M", "mini_batch": "M", "batch": "M", "m": "M"}


@dataclass
class Measured:
    """One success rate of ours, with where it comes from."""

    controller: str
    grid: str
    pct: float
    walks: int | None = None
    configs: int | None = None
    condition: dict[str, Any] = field(default_factory=dict)
    cpg_walks: int | None = None  #: the CPG's walks on the same configurations
    cpg_ratio: float | None = None
    spread: float | None = None
    source: str = ""
    note: str = ""
    physics: str = "exact"  #: the physics mode that made it (exact unless a file says other)

    @property
    def split(self) -> str | None:
        return split_of(self.grid)

    def cond(self) -> dict[str, Any]:
        out = dict(DEFAULTS)
        out.update(self.condition)
        return out

    def count(self) -> str:
        """'332/1240 (26.77 %)' or '26.77 %'."""
        if self.walks is not None and self.configs:
            return f"{self.walks}/{self.configs} ({self.pct:.2f} %)"
        return f"{self.pct:.2f} %"


def split_of(label: str) -> str | None:
    """The paper split of a grid label ('sub2_val' -> 'val'), or None."""
    hits = [s for s in SPLITS if re.search(rf"(^|[_\-.]){s}($|[_\-.])", str(label))]
    return hits[0] if len(hits) == 1 else None


def close(a: Any, b: Any) -> bool:
    """Two condition values equal: numbers to 1e-9 (relative), anything else as text."""
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    except (TypeError, ValueError):
        return str(a) == str(b)


def matches(cell: Cell, m: Measured, ignore: tuple[str, ...] = ()) -> bool:
    """Same controller and split, and every condition of the cell (but ``ignore``'s) equal."""
    if cell.controller != m.controller or cell.split != m.split:
        return False
    cond = m.cond()
    return all(k in cond and close(cond[k], v) for k, v in cell.condition if k not in ignore)


def fmt_cond(cond: dict[str, Any]) -> str:
    """A condition as the report shows it ('M = 40, l2 = 0.5'), defaults left out."""
    shown = {k: v for k, v in sorted(cond.items()) if not (k in DEFAULTS and close(v,
                                                                                    DEFAULTS[k]))}
    return ", ".join(f"{k} = {v:g}" if isinstance(v, int | float) else f"{k} = {v}"
                     for k, v in shown.items())  # fmt: skip


class Sources:
    """The result files under one folder, read once; a missing file is None, a malformed one
    a BipedError naming it."""

    def __init__(self, root: str | Path, label: str | None = None) -> None:
        self.root = Path(root)
        self.label = Path(label if label is not None else root).as_posix()
        if not self.root.is_dir():
            raise BipedError(f"results folder {self.root} does not exist" if not
                             self.root.exists() else f"{self.root} is not a folder")  # fmt: skip
        self._cache: dict[str, Any] = {}

    def rel(self, name: str) -> str:
        """A file as the report shows it (under the folder's label, not its absolute path)."""
        return f"{self.label}/{name}"

    def csv(self, name: str) -> tuple[dict[str, Any], list[dict[str, Any]]] | None:
        """(header, rows) of a grid results CSV, or None."""
        from biped_mj.experiments.grid import read_header, read_results

        key = "csv:" + name
        if key not in self._cache:
            path = self.root / name
            if not path.is_file():
                self._cache[key] = None
            else:
                try:
                    rows = read_results(path)
                    if rows and not {"u0", "ramp_deg", "success"} <= set(rows[0]):
                        raise ValueError("no u0, ramp_deg and success columns")
                    self._cache[key] = (read_header(path), rows)
                except (ValueError, KeyError, TypeError) as e:
                    raise BipedError(f"{path} is not a results CSV ({e})") from None
        return self._cache[key]

    def json(self, name: str, what: str = "result file") -> Any:
        """A JSON file's content, or None when it is missing (malformed: BipedError)."""
        from biped_mj.files import read_json

        key = "json:" + name
        if key not in self._cache:
            path = self.root / name
            self._cache[key] = read_json(path, f"JSON {what}") if path.is_file() else None
        return self._cache[key]

    def table(self, name: str) -> dict[str, Any] | None:
        """A self-describing JSON table, checked for its shape; None when missing."""
        doc = self.json(name, "table")
        if doc is None:
            return None
        path = self.root / name
        if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list):
            raise BipedError(f"{path}: a result table needs an object with a 'rows' list")
        for i, row in enumerate(doc["rows"]):
            if not isinstance(row, dict):
                raise BipedError(f"{path}: row {i} is not an object")
            share_pcts(row)
        return doc

    def table_rows(self, name: str) -> list[Measured]:
        """The success rows of a JSON table as measurements (rows without a rate skipped)."""
        doc = self.table(name)
        if doc is None:
            return []
        out = []
        path = self.root / name
        proto = doc.get("protocol") if isinstance(doc.get("protocol"), dict) else {}
        mode = proto.get("physics") if isinstance(proto.get("physics"), str) else "exact"
        for i, row in enumerate(doc["rows"]):
            cond = row.get("condition") or {}
            if not isinstance(cond, dict):
                raise BipedError(f"{path}: row {i}: 'condition' is not an object")
            cond = {ALIASES.get(k, k): v for k, v in cond.items()}
            for k in ("l2", "L2", "M", "batch_size", "dropout", "configuration",
                      "architecture", "roughness", "mass_scale", "torque_limit"):  # fmt: skip
                if k in row and ALIASES.get(k, k) not in cond:
                    cond[ALIASES.get(k, k)] = row[k]
            walks, configs = row.get("walks"), row.get("configs")
            pct = row.get("success_pct")
            try:
                if pct is None and walks is not None and configs:
                    pct = 100.0 * float(walks) / float(configs)
                if pct is None:
                    continue
                out.append(Measured(
                    str(row.get("controller", "?")), str(row.get("grid", "?")), float(pct),
                    None if walks is None else int(walks),
                    None if configs is None else int(configs), cond,
                    spread=None if row.get("spread_pct") is None else float(row["spread_pct"]),
                    cpg_ratio=None if row.get("cpg_ratio") is None else float(row["cpg_ratio"]),
                    cpg_walks=None if row.get("cpg_walks") is None else int(row["cpg_walks"]),
                    source=self.rel(name), physics=str(row.get("physics", mode))))  # fmt: skip
            except (TypeError, ValueError) as e:
                raise BipedError(f"{path}: row {i}: {e}") from None
        return out

    # --------------------------------------------------------------- the CPG, same configs
    def cpg_on(self, grid: str, configs: list[dict[str, Any]] | None = None,
               prefix: str = "cpg_mujoco") -> tuple[int, int] | None:  # fmt: skip
        """(walks, n) of the CPG on the configurations of a grid (a paper grid or a sub-grid)
        or on ``configs`` (result rows of that grid's split: :func:`config_key` fields), from
        ``<prefix>_<split>.csv``; None when the file is missing or lacks a configuration."""
        split = split_of(grid)
        if split is None:
            return None
        got = self.csv(f"{prefix}_{split}.csv")
        if got is None:
            return None
        verdict = {config_key(r): bool(r["success"]) for r in got[1]}
        if configs is None:
            from biped_mj.experiments.grid import grid_points, is_grid_name

            if not is_grid_name(grid):
                return None
            configs = [{"u0": float(u), "ramp_deg": float(r)} for u, r in grid_points(grid)]
        hits = [verdict.get(config_key(c)) for c in configs]
        if any(h is None for h in hits):
            return None
        return sum(bool(h) for h in hits), len(hits)


def with_cpg(src: Sources, m: Measured,
             configs: list[dict[str, Any]] | None = None) -> Measured:  # fmt: skip
    """Fill the CPG's walks on the same configurations (``configs``: the measurement's rows;
    None: its grid's), and the ratio."""
    if m.controller != "cpg" and m.cpg_walks is None:
        got = src.cpg_on(m.grid, configs)
        if got is not None and (m.configs is None or got[1] == m.configs):
            m.cpg_walks = got[0]
            if m.cpg_ratio is None and got[0] and m.walks is not None:
                m.cpg_ratio = m.walks / got[0]
    return m


def grid_name(header: dict[str, Any], fallback: str) -> str:
    job = header.get("job") if isinstance(header.get("job"), dict) else {}
    g = header.get("grid") or job.get("grid") or job.get("set")
    if isinstance(g, dict):
        return str(g.get("name") or g.get("grid") or fallback)
    return str(g) if g else fallback


def physics_text(header: dict[str, Any]) -> str:
    for h in (header, header.get("job") or {}):
        if isinstance(h, dict) and h.get("physics"):
            p = h["physics"]
            return p if isinstance(p, str) else json.dumps(p, sort_keys=True)
    return "exact (not recorded: the file predates the physics field; exact is the default)"


def grid_csv(src: Sources, name: str, controller: str, note: str = "") -> Measured | None:
    got = src.csv(name)
    if got is None:
        return None
    header, rows = got
    walks = sum(bool(r["success"]) for r in rows)
    mode = ((header.get("job") or {}).get("physics") or {}).get("mode")
    if mode and mode != "exact":  # every number says which physics made it
        note = ", ".join(x for x in (note, f"{mode} mode") if x)
    m = Measured(controller, grid_name(header, split_of(name.replace("_full", "")) or name),
                 100.0 * walks / len(rows) if rows else
                 math.nan, walks, len(rows), source=src.rel(name), note=note,
                 physics=mode or "exact")  # fmt: skip
    if controller != "cpg":
        with_cpg(src, m, rows)
    return m


_RUN = re.compile(r"^selected_(?P<run>(?P<scen>torque|position|pid)_(?P<rest>.+))\.json$")


@dataclass
class Selection:
    """One ``selected_<run>.json`` with its ``selection_<run>.csv``."""

    run: str
    scenario: str
    controller: str
    condition: dict[str, Any]
    record: dict[str, Any]
    file: str
    curve: tuple[dict[str, Any], list[dict[str, Any]]] | None

    def measured(self, src: Sources) -> list[Measured]:
        out = []
        scan = (self.record.get("physics") or {}).get("mode", "exact")
        for label, s in sorted((self.record.get("scores") or {}).items()):
            try:
                walks, n = int(s["walks"]), int(s["n"])
            except (KeyError, TypeError, ValueError):
                raise BipedError(f"{self.file}: score {label!r} has no walks and n") from None
            m = Measured(self.controller, label, 100.0 * walks / n if n else math.nan, walks,
                         n, dict(self.condition), source=self.file,
                         note=f"run {self.run}, epoch {self.record.get('epoch')}",
                         physics=str(s.get("physics", scan)))  # fmt: skip
            out.append(with_cpg(src, m))
        return out

    def epochs(self) -> int | None:
        if self.curve is None:
            return None
        eps = [int(r["epoch"]) for r in self.curve[1] if r.get("epoch") not in (None, "")]
        return max(eps) if eps else None

    def val_walks(self) -> int:
        scores = self.record.get("scores") or {}
        return sum(int((scores.get(s) or {}).get("walks", 0))
                   for s in self.record.get("selection_sets") or [])  # fmt: skip


def read_curve(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]] | None:
    import csv

    if not path.is_file():
        return None
    head: dict[str, Any] = {}
    lines = []
    for line in path.read_text().splitlines():
        if line.startswith("# "):
            k, _, v = line[2:].partition(": ")
            try:
                head[k] = json.loads(v)
            except json.JSONDecodeError:
                head[k] = v
        elif line.strip():
            lines.append(line)
    rows = []
    for r in csv.DictReader(lines):
        row: dict[str, Any] = {}
        for k, v in r.items():
            try:
                row[k] = float(v) if v not in ("", None) else None
            except ValueError:
                row[k] = v
        rows.append(row)
    return head, rows


def selections(src: Sources) -> list[Selection]:
    """Every selection record under the results folder, sorted by run name."""
    out = []
    for path in sorted(src.root.glob("selected_*.json")):
        m = _RUN.match(path.name)
        if not m:
            continue
        rec = src.json(path.name, "selection record")
        if not isinstance(rec, dict) or not isinstance(rec.get("scores"), dict):
            raise BipedError(f"{path}: a selection record needs a 'scores' object")
        scen, rest = m["scen"], m["rest"]
        cond: dict[str, Any] = {}
        lm = re.fullmatch(r"l2-(?P<l2>[0-9.eE+-]+)_m(?P<m>[0-9]+)(?:_(?P<init>learned))?", rest)
        if lm:
            cond = {"l2": float(lm["l2"]), "M": int(lm["m"])}
            if lm["init"]:  # trained with a learned initial LSTM state (`--initial-state`)
                cond["initial_state"] = lm["init"]
        else:  # a PID replacement: "<architecture>[_m<M>][_learned]" (M 199 when absent)
            am = re.fullmatch(r"(?P<arch>.+?)(?:_m(?P<m>[0-9]+))?(?:_(?P<init>learned))?", rest)
            cond = {"architecture": am["arch"]}
            if am["m"]:
                cond["M"] = int(am["m"])
            if am["init"]:
                cond["initial_state"] = am["init"]
        controller = {"torque": "torque", "position": "nn+pid", "pid": "nn+nn"}[scen]
        curve = read_curve(src.root / f"selection_{m['run']}.csv")
        out.append(Selection(m["run"], scen, controller, cond, rec, src.rel(path.name), curve))
    return out


def selected(sels: list[Selection], scenario: str) -> Selection | None:
    """The scenario's selected run: most walks on its selection sets (ties: run name). For
    the PID replacement only the LSTM run (``c1``) counts: the feed-forward ones are Table 4's
    ablation."""
    cands = [s for s in sels if s.scenario == scenario
             and (scenario != "pid" or s.condition.get("architecture") == "c1")]  # fmt: skip
    if not cands:
        return None
    return sorted(cands, key=lambda s: (-s.val_walks(), s.run))[0]


def best(ms: list[Measured]) -> Measured | None:
    """The measurement with the most configurations (a full grid before a sub-grid), the exact
    mode's before another mode's of the same size."""
    if not ms:
        return None
    return sorted(ms, key=lambda m: (-(m.configs or 0), m.physics != "exact", m.source,
                                     m.grid))[0]  # fmt: skip


def share_pcts(row: dict[str, Any]) -> None:
    """In place: a COG/ZMP row written by ``biped-mj stability-table`` carries its shares as
    fractions under ``shares``; the report reads them as ``cog_share_pct``/``zmp_share_pct``."""
    shares = row.get("shares")
    if isinstance(shares, dict):
        for name in ("cog", "zmp"):
            v = shares.get(name)
            if f"{name}_share_pct" not in row and isinstance(v, int | float):
                row[f"{name}_share_pct"] = 100.0 * float(v)


def moduli(row: dict[str, Any]) -> list[float]:
    if row.get("moduli") is not None:
        return [float(v) for v in row["moduli"]]
    out = []
    for e in row.get("eigenvalues") or []:
        if isinstance(e, list | tuple) and len(e) == 2:
            out.append(math.hypot(float(e[0]), float(e[1])))
        elif isinstance(e, dict):
            out.append(math.hypot(float(e.get("re", 0)), float(e.get("im", 0))))
        elif isinstance(e, str):
            out.append(abs(complex(e.replace(" ", "").replace("i", "j"))))
        else:
            out.append(abs(float(e)))
    return out


#: significant digits to which :func:`config_key` compares a configuration's fields: most files
#: store full float precision, but some were written with ``%.6g`` (``-6.06667``); distinct
#: points of any grid, roughness, mass or limit level differ well within six digits
KEY_DIGITS = 6
#: the fields of a configuration (:class:`~biped_mj.physics.config.RunConfig`) and the value a
#: blank field means
KEY_FIELDS = (("u0", 0.0), ("ramp_deg", 0.0), ("roughness", 0.0), ("mass_scale", 1.0),
              ("torque_limit", math.inf))  # fmt: skip


def _digits(v: float) -> float:
    return float(f"{v:.{KEY_DIGITS}g}")


def config_key(row: dict[str, Any]) -> tuple:
    """The configuration of a result row, the one rule for "the same configurations": the
    five :data:`KEY_FIELDS` to :data:`KEY_DIGITS` significant digits; a missing or blank
    (NaN) field is its default, six joint torque limits a tuple."""
    out: list[Any] = []
    for k, d in KEY_FIELDS:
        raw = row.get(k, d)
        if isinstance(raw, tuple | list):  # six joint torque limits
            out.append(tuple(_digits(float(x)) for x in raw))
            continue
        v = float(raw)
        out.append(d if math.isnan(v) else _digits(v))
    return tuple(out)


@dataclass(frozen=True)
class Comparison:
    """Walking success of a pipeline and of the CPG on one set of configurations."""

    label: str
    n: int
    walks: int
    cpg_walks: int
    both: int
    only_net: int
    only_cpg: int

    @property
    def rate(self) -> float:
        return self.walks / self.n if self.n else math.nan

    @property
    def cpg_rate(self) -> float:
        return self.cpg_walks / self.n if self.n else math.nan

    @property
    def ratio(self) -> float:
        return self.walks / self.cpg_walks if self.cpg_walks else math.inf


def compare(rows: list[dict[str, Any]], cpg_rows: list[dict[str, Any]],
            label: str = "") -> Comparison:  # fmt: skip
    """Match a pipeline's result rows with the CPG's rows of the same configurations.

    Raises BipedError naming the first configuration the CPG results lack.
    """
    cpg = {config_key(r): bool(r["success"]) for r in cpg_rows}
    both = only_net = only_cpg = walks = cw = 0
    for r in rows:
        k = config_key(r)
        if k not in cpg:
            raise BipedError(f"{label or 'results'}: the CPG results have no configuration "
                             f"u0={r['u0']:g}, ramp_deg={r['ramp_deg']:g} "
                             f"(roughness {r.get('roughness', 0):g}); give the CPG grid that "
                             "contains it")  # fmt: skip
        a, b = bool(r["success"]), cpg[k]
        walks += a
        cw += b
        both += a and b
        only_net += a and not b
        only_cpg += b and not a
    return Comparison(label, len(rows), walks, cw, both, only_net, only_cpg)


def cpg_file(cpg_dir: str | Path, split: str, preset: str = "taga") -> Path:
    """The CPG's full-grid results of ``split`` in ``cpg_dir``: ``cpg_mujoco_<split>.csv`` for
    Taga's parameters (the default preset), ``cpg_<preset>_<split>.csv`` for another preset
    (``cpg_wide_train.csv``: Table 13's CPG)."""
    stem = "cpg_mujoco" if preset == "taga" else f"cpg_{preset}"
    return Path(cpg_dir) / f"{stem}_{split}.csv"


