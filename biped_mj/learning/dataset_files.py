"""The HDF5 file format of the supervised data sets (self-describing, robomimic-style).

One file holds one scenario's train/val/test patterns, already decimated to 100 Hz and
rescaled to [-0.5, 0.5] with min/max fitted on the train split::

    /                      attrs: format="biped-mj-dataset", format_version=1, scenario,
                                  package_version, git_commit, command, created (ISO 8601,
                                  UTC), meta_keys (JSON list) and one JSON-string attribute
                                  per meta key (e.g. cpg_params, grid, filter)
    /channels/inputs       (Cin,) str   input channel names, in channel order
    /channels/outputs      (Cout,) str  output channel names
    /channels/input_units  (Cin,) str   physical unit of each input (e.g. "rad", "N m")
    /channels/output_units (Cout,) str
    /scaling/inputs        group: names, min, max, offset, scale (float64), passthrough
    /scaling/outputs       (uint8) datasets; attr "json" = MinMaxScaling.to_dict()
    /<split>               for split in train, val, test (train required); attrs n_patterns,
                           n_samples, scaled=True
    /<split>/inputs        (P, T, Cin) float32, SCALED
    /<split>/outputs       (P, T, Cout) float32, SCALED
    /<split>/patterns/<c>  (P,) one 1-D dataset per per-pattern column (u0, ramp_deg and any
                           metrics such as mean_speed, min_height); group attr "columns"
                           (JSON list) keeps their order

The scaled arrays are ``y = (x - offset) * scale`` of the physical values (see
:mod:`biped_mj.learning.scaling`); ``/scaling`` gives everything needed to undo it.

:func:`write_dataset` takes PHYSICAL inputs/outputs and applies the scalings itself, and
writes atomically: to a temporary file in the target directory, fsync, then ``os.replace``;
a failure leaves neither a partial target nor the temporary file behind.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from biped_mj import __version__
from biped_mj.errors import BipedError
from biped_mj.files import atomic_path, git_commit, plain, shown_path
from biped_mj.learning.names import SCENARIOS
from biped_mj.learning.scaling import MinMaxScaling

FORMAT = "biped-mj-dataset"
FORMAT_VERSION = 1
SPLITS = ("train", "val", "test")
REQUIRED_PATTERN_COLUMNS = ("u0", "ramp_deg")
#: Root attributes written by the format itself; meta keys may not use these names.
RESERVED_ATTRS = (
    "format",
    "format_version",
    "scenario",
    "package_version",
    "git_commit",
    "command",
    "created",
    "meta_keys",
)
_STR = h5py.string_dtype(encoding="utf-8")


@dataclass
class SplitData:
    """One split's patterns in PHYSICAL units (the writer scales them).

    Attributes:
        inputs: (P, T, Cin) network inputs in the units of ``input_units``.
        outputs: (P, T, Cout) network targets in the units of ``output_units``.
        patterns: per-pattern columns, each shape (P,): at least ``u0`` (CPG tonic input,
            dimensionless) and ``ramp_deg`` (terrain slope, degrees), plus any metrics
            (e.g. ``mean_speed`` in m/s, ``min_height`` in m). Numeric, bool or str.
    """

    inputs: np.ndarray
    outputs: np.ndarray
    patterns: dict[str, np.ndarray] = field(default_factory=dict)


def _dumps(value: Any) -> str:
    return json.dumps(plain(value, nonfinite="keep"), sort_keys=True, allow_nan=True)


def _check_names(label: str, names: Sequence[str], n: int) -> tuple[str, ...]:
    names = tuple(str(s) for s in names)
    if len(names) != n:
        raise BipedError(f"{label}: {len(names)} entries for {n} channels")
    return names


def _validate_split(
    name: str, sd: SplitData, cin: int, cout: int
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    x = np.asarray(sd.inputs)
    y = np.asarray(sd.outputs)
    if x.ndim != 3 or x.shape[-1] != cin:
        raise BipedError(f"split {name!r}: inputs have shape {x.shape}, expected (P, T, {cin})")
    if y.ndim != 3 or y.shape[-1] != cout:
        raise BipedError(f"split {name!r}: outputs have shape {y.shape}, expected (P, T, {cout})")
    if x.shape[:2] != y.shape[:2]:
        raise BipedError(f"split {name!r}: inputs {x.shape} and outputs {y.shape} differ in (P, T)")
    for label, a in (("inputs", x), ("outputs", y)):
        if not np.all(np.isfinite(a)):
            raise BipedError(f"split {name!r}: {label} contain NaN or inf")
    missing = [c for c in REQUIRED_PATTERN_COLUMNS if c not in sd.patterns]
    if missing:
        raise BipedError(f"split {name!r}: patterns table lacks columns {missing}")
    cols: dict[str, np.ndarray] = {}
    for c, v in sd.patterns.items():
        a = np.asarray(v)
        if a.shape != (x.shape[0],):
            raise BipedError(
                f"split {name!r}: pattern column {c!r} has shape {a.shape}, expected "
                f"({x.shape[0]},)"
            )
        if "/" in c or not c:
            raise BipedError(f"split {name!r}: bad pattern column name {c!r}")
        cols[str(c)] = a
    return x, y, cols


def _write_scaling(group: h5py.Group, s: MinMaxScaling) -> None:
    group.create_dataset("names", data=np.array(s.names, dtype=object), dtype=_STR)
    group.create_dataset("min", data=s.data_min)
    group.create_dataset("max", data=s.data_max)
    group.create_dataset("offset", data=s.offset)
    group.create_dataset("scale", data=s.scale)
    group.create_dataset("passthrough", data=s.passthrough.astype(np.uint8))
    group.attrs["json"] = _dumps(s.to_dict())
    group.attrs["map"] = "y = (x - offset) * scale; [min, max] -> [-0.5, 0.5]"


def _write_split(
    f: h5py.File,
    name: str,
    x: np.ndarray,
    y: np.ndarray,
    cols: dict[str, np.ndarray],
    scaling_in: MinMaxScaling,
    scaling_out: MinMaxScaling,
) -> None:
    g = f.create_group(name)
    p, t = x.shape[:2]
    g.attrs["n_patterns"] = p
    g.attrs["n_samples"] = t
    g.attrs["scaled"] = True
    for label, a, s in (("inputs", x, scaling_in), ("outputs", y, scaling_out)):
        scaled = s.transform(a).astype(np.float32)
        g.create_dataset(
            label,
            data=scaled,
            chunks=(1, t, a.shape[-1]) if p else None,
            compression="gzip" if p else None,
            compression_opts=4 if p else None,
            shuffle=bool(p),
        )
    pg = g.create_group("patterns")
    pg.attrs["columns"] = _dumps(list(cols))
    for c, a in cols.items():
        if a.dtype.kind in "UO":
            pg.create_dataset(c, data=np.array([str(v) for v in a], dtype=object), dtype=_STR)
        elif a.dtype.kind == "b":
            pg.create_dataset(c, data=a.astype(np.uint8)).attrs["bool"] = True
        else:
            pg.create_dataset(c, data=a)


def _check_train_fit(
    x: np.ndarray, y: np.ndarray, scaling_in: MinMaxScaling, scaling_out: MinMaxScaling
) -> None:
    for label, a, s in (("scaling_in", x, scaling_in), ("scaling_out", y, scaling_out)):
        a2 = a.reshape(-1, a.shape[-1]).astype(np.float64)
        lo, hi = a2.min(axis=0), a2.max(axis=0)
        tol = 1e-9 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        off = ~s.passthrough & ((np.abs(lo - s.data_min) > tol) | (np.abs(hi - s.data_max) > tol))
        if off.any():
            bad = [s.names[j] for j in np.nonzero(off)[0]]
            raise BipedError(
                f"{label} was not fitted on the train split: min/max differ for channels "
                f"{bad} (use MinMaxScaling.fit(train data), or require_train_fit=False)"
            )


def write_dataset(
    path: str | os.PathLike[str],
    scenario: str,
    splits: Mapping[str, SplitData],
    input_names: Sequence[str],
    output_names: Sequence[str],
    input_units: Sequence[str],
    output_units: Sequence[str],
    scaling_in: MinMaxScaling,
    scaling_out: MinMaxScaling,
    meta: Mapping[str, Any] | None = None,
    command: str = "",
    overwrite: bool = False,
    require_train_fit: bool = True,
) -> Path:
    """Write a data set file atomically; return its path.

    Args:
        path: the ``.h5`` file to create.
        scenario: "torque", "position" or "pid".
        splits: split name ("train" required, "val", "test") -> :class:`SplitData` in
            PHYSICAL units; they are scaled here with ``scaling_in``/``scaling_out``.
        input_names, output_names: channel names, in channel order.
        input_units, output_units: the physical unit of each channel.
        scaling_in, scaling_out: the :class:`MinMaxScaling` of inputs / outputs, fitted on
            the train split (checked when ``require_train_fit``).
        meta: extra provenance, one root attribute per key holding ``json.dumps(value)``
            (numpy arrays, tuples and objects with ``to_attrs()``/``to_dict()`` allowed),
            e.g. ``cpg_params``, ``grid``, ``filter`` (:meth:`FilterDesign.to_attrs`).
        command: the command line that made the file.
        overwrite: replace an existing file (``biped-mj datasets build`` always does, once the
            build has succeeded: every command replaces its outputs).
        require_train_fit: check that the train split's per-channel min/max equal the
            scalings' (i.e. they were fitted on train, as the paper prescribes).

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
        ValueError: inconsistent names, shapes, scenario, split names or meta keys.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(
            f"{path} already exists; pass overwrite=True to replace it"
        )
    if scenario not in SCENARIOS:
        raise BipedError(f"scenario {scenario!r} is not one of {SCENARIOS}")
    unknown = [s for s in splits if s not in SPLITS]
    if unknown:
        raise BipedError(f"unknown split names {unknown}; allowed {SPLITS}")
    if "train" not in splits:
        raise BipedError("splits must include 'train' (the scalings are fitted on it)")
    input_names = tuple(str(n) for n in input_names)
    output_names = tuple(str(n) for n in output_names)
    cin, cout = len(input_names), len(output_names)
    input_units = _check_names("input_units", input_units, cin)
    output_units = _check_names("output_units", output_units, cout)
    if scaling_in.names != input_names:
        raise BipedError(
            f"scaling_in channels {list(scaling_in.names)} differ from input_names "
            f"{list(input_names)}"
        )
    if scaling_out.names != output_names:
        raise BipedError(
            f"scaling_out channels {list(scaling_out.names)} differ from output_names "
            f"{list(output_names)}"
        )
    meta = dict(meta or {})
    clash = [k for k in meta if k in RESERVED_ATTRS]
    if clash:
        raise BipedError(f"meta keys {clash} collide with the format's attributes")
    meta_json = {str(k): _dumps(v) for k, v in meta.items()}
    checked = {
        name: _validate_split(name, sd, cin, cout)
        for name, sd in sorted(splits.items(), key=lambda kv: SPLITS.index(kv[0]))
    }
    if checked["train"][0].shape[0] == 0:
        raise BipedError("the train split has no patterns")
    if require_train_fit:
        _check_train_fit(checked["train"][0], checked["train"][1], scaling_in, scaling_out)

    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["scenario"] = scenario
        f.attrs["package_version"] = __version__
        f.attrs["git_commit"] = git_commit()
        f.attrs["command"] = command
        f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        f.attrs["meta_keys"] = _dumps(list(meta_json))
        for k, v in meta_json.items():
            f.attrs[k] = v
        ch = f.create_group("channels")
        for label, names in (
            ("inputs", input_names),
            ("outputs", output_names),
            ("input_units", input_units),
            ("output_units", output_units),
        ):
            ch.create_dataset(label, data=np.array(names, dtype=object), dtype=_STR)
        sc = f.create_group("scaling")
        _write_scaling(sc.create_group("inputs"), scaling_in)
        _write_scaling(sc.create_group("outputs"), scaling_out)
        sc.attrs["fitted_on"] = "train"
        for name, (x, y, cols) in checked.items():
            _write_split(f, name, x, y, cols, scaling_in, scaling_out)
    return path


def _read_scaling(group: h5py.Group) -> MinMaxScaling:
    return MinMaxScaling.from_dict(
        {
            "names": list(group["names"].asstr()[()]),
            "min": group["min"][()],
            "max": group["max"][()],
            "passthrough": group["passthrough"][()].astype(bool),
        }
    )


def _strs(ds: h5py.Dataset) -> tuple[str, ...]:
    return tuple(str(s) for s in ds.asstr()[()])


@dataclass(frozen=True)
class Dataset:
    """An opened data set file (metadata read eagerly; split arrays read on demand).

    Attributes:
        path: the file.
        scenario: "torque", "position" or "pid".
        input_names, output_names, input_units, output_units: channel names and units.
        scaling_in, scaling_out: the scalings the stored arrays went through.
        meta: the caller's meta dict (JSON-decoded).
        provenance: package_version, git_commit, command, created, format_version.
        splits: names of the splits present, in train/val/test order.
    """

    path: Path
    scenario: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    scaling_in: MinMaxScaling
    scaling_out: MinMaxScaling
    meta: dict[str, Any]
    provenance: dict[str, Any]
    splits: tuple[str, ...]
    shapes: dict[str, tuple[tuple[int, ...], tuple[int, ...]]]

    def _check_split(self, name: str) -> None:
        if name not in self.splits:
            raise KeyError(f"{self.path}: no split {name!r}; splits are {list(self.splits)}")

    def split(self, name: str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """(inputs (P, T, Cin) float32 SCALED, outputs (P, T, Cout) float32 SCALED, patterns)."""
        self._check_split(name)
        with h5py.File(self.path, "r") as f:
            x = f[name]["inputs"][()]
            y = f[name]["outputs"][()]
        return x, y, self.patterns(name)

    def patterns(self, name: str) -> dict[str, np.ndarray]:
        """The per-pattern table of split ``name``: column -> (P,) array, in stored order."""
        self._check_split(name)
        with h5py.File(self.path, "r") as f:
            pg = f[name]["patterns"]
            order = json.loads(pg.attrs["columns"]) if "columns" in pg.attrs else list(pg)
            cols: dict[str, np.ndarray] = {}
            for c in order:
                ds = pg[c]
                if h5py.check_string_dtype(ds.dtype) is not None:
                    cols[c] = np.array(ds.asstr()[()], dtype=str)
                elif ds.attrs.get("bool", False):
                    cols[c] = ds[()].astype(bool)
                else:
                    cols[c] = ds[()]
        return cols

    def physical(self, name: str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Like :meth:`split` but inputs/outputs mapped back to physical units (float64)."""
        x, y, cols = self.split(name)
        return self.scaling_in.inverse(x), self.scaling_out.inverse(y), cols

    def n_patterns(self, name: str) -> int:
        return self.shapes[name][0][0]


def read_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Open a data set file written by :func:`write_dataset`.

    Raises:
        FileNotFoundError: no such file.
        ValueError: not an HDF5 file, or not this format / version (names the path and
            what is missing).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such data set file")
    if path.is_dir():
        raise BipedError(f"{path} is a directory, not a data set file (.h5)")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        reason = " ".join(str(e).split())
        if "signature not found" in reason:
            reason = "no HDF5 signature"
        raise BipedError(f"{path}: not an HDF5 file ({reason[:200]})") from None
    with f:
        fmt = f.attrs.get("format")
        if fmt is None:
            raise BipedError(f"{path}: not a {FORMAT} file (root attribute 'format' is missing)")
        if fmt != FORMAT:
            raise BipedError(f"{path}: format is {fmt!r}, not {FORMAT!r}")
        version = int(f.attrs.get("format_version", -1))
        if version != FORMAT_VERSION:
            raise BipedError(
                f"{path}: format_version {version} is not supported (this reader: {FORMAT_VERSION})"
            )
        required = [
            "channels/inputs",
            "channels/outputs",
            "channels/input_units",
            "channels/output_units",
            "scaling/inputs",
            "scaling/outputs",
        ]
        missing = [r for r in required if r not in f]
        missing += [a for a in ("scenario", "meta_keys") if a not in f.attrs]
        splits = tuple(s for s in SPLITS if s in f)
        if not splits:
            missing.append("any split group (train/val/test)")
        for s in splits:
            missing += [f"{s}/{d}" for d in ("inputs", "outputs", "patterns") if d not in f[s]]
        if missing:
            raise BipedError(f"{path}: {FORMAT} file is missing {missing}")
        meta_keys = json.loads(f.attrs["meta_keys"])
        absent = [k for k in meta_keys if k not in f.attrs]
        if absent:
            raise BipedError(f"{path}: meta attributes {absent} listed in meta_keys are missing")
        meta = {k: json.loads(f.attrs[k]) for k in meta_keys}
        provenance = {
            k: (f.attrs[k].item() if isinstance(f.attrs.get(k), np.generic) else f.attrs.get(k))
            for k in ("format_version", "package_version", "git_commit", "command", "created")
        }
        ds = Dataset(
            path=path,
            scenario=str(f.attrs["scenario"]),
            input_names=_strs(f["channels/inputs"]),
            output_names=_strs(f["channels/outputs"]),
            input_units=_strs(f["channels/input_units"]),
            output_units=_strs(f["channels/output_units"]),
            scaling_in=_read_scaling(f["scaling/inputs"]),
            scaling_out=_read_scaling(f["scaling/outputs"]),
            meta=meta,
            provenance=provenance,
            splits=splits,
            shapes={s: (f[s]["inputs"].shape, f[s]["outputs"].shape) for s in splits},
        )
    if ds.scaling_in.names != ds.input_names or ds.scaling_out.names != ds.output_names:
        raise BipedError(f"{path}: /scaling channel names differ from /channels")
    return ds


def info(path: str | os.PathLike[str]) -> str:
    """A human-readable summary of a data set file."""
    d = read_dataset(path)
    lines = [f"{d.path}: {FORMAT} v{d.provenance['format_version']}, scenario {d.scenario!r}"]
    p = d.provenance
    lines.append(
        f"  made by biped_mj {p['package_version']} at commit {p['git_commit']} on {p['created']}"
    )
    if p.get("command"):
        lines.append(f"  command: {p['command']}")
    for s in d.splits:
        (xi, xo) = d.shapes[s]
        cols = d.patterns(s)
        lines.append(f"  {s}: {xi[0]} patterns, inputs {xi}, outputs {xo}")
        for c, v in cols.items():
            if v.size and v.dtype.kind in "iuf":
                lines.append(f"    {c}: {np.min(v):.6g} .. {np.max(v):.6g}")
            else:
                lines.append(f"    {c}: {v.dtype} x{v.size}")
    for label, names, units, sc in (
        ("inputs", d.input_names, d.input_units, d.scaling_in),
        ("outputs", d.output_names, d.output_units, d.scaling_out),
    ):
        lines.append(f"  {label} ({len(names)}), train range -> [-0.5, 0.5]:")
        for u, desc in zip(units, sc.describe(), strict=True):
            lines.append(f"    {desc} [{u}]")
    filt = d.meta.get("filter")
    if isinstance(filt, dict):
        lines.append(
            "  filter: {} -> {} Hz, stages {} taps {}, passband {} Hz ripple {:.4g} dB, "
            "stopband {} Hz attenuation {:.4g} dB, zero phase".format(
                filt.get("fs_in_hz"),
                filt.get("fs_out_hz"),
                filt.get("stage_factors"),
                filt.get("stage_numtaps"),
                filt.get("passband_hz"),
                float(filt.get("measured_ripple_db", float("nan"))),
                filt.get("stopband_hz"),
                float(filt.get("measured_attenuation_db", float("nan"))),
            )
        )
    others = [k for k in d.meta if k != "filter"]
    if others:
        lines.append(f"  meta: {', '.join(others)}")
    return "\n".join(lines)


def clip_outputs(src: str | os.PathLike[str], dst: str | os.PathLike[str],
                 limits: Mapping[str, float], command: str = "") -> Path:  # fmt: skip
    """Copy a data set with its output channels clipped to +-``limits`` (channel name -> limit
    in the channel's physical unit, e.g. Tr1..Tr6 in N m: Table 10's torque targets clipped to
    the torque limit). The scaling is kept (a network trained on the copy is read with the
    original's scaling), so the clipped targets fill less of [-0.5, 0.5].

    An existing ``dst`` clipped from the same source file (its ``created`` stamp) to the
    same limits is kept as it is, so that training runs resuming on it stay valid.
    """
    d = read_dataset(src)
    unknown = [k for k in limits if k not in d.output_names]
    if unknown:
        raise ValueError(f"{d.path} has no output channel(s) {unknown} ({list(d.output_names)})")
    lim = np.array([limits.get(c, np.inf) for c in d.output_names], dtype=float)
    if np.any(~(lim > 0)):
        raise ValueError(f"limits must be > 0, got {dict(limits)}")
    clipped = {c: float(v) for c, v in zip(d.output_names, lim, strict=True)}
    source = {"path": shown_path(d.path), "created": d.provenance.get("created")}
    if Path(dst).is_file():
        try:
            old = read_dataset(dst).meta
        except BipedError:
            old = {}
        if old.get("clipped_outputs") == clipped and old.get("clipped_source") == source:
            return Path(dst)
    splits = {}
    for name in d.splits:
        x, y, cols = d.physical(name)
        splits[name] = SplitData(x, np.clip(y, -lim, lim), cols)
    meta = {**d.meta, "clipped_outputs": clipped, "clipped_from": shown_path(d.path),
            "clipped_source": source}  # fmt: skip
    return write_dataset(dst, d.scenario, splits, d.input_names, d.output_names, d.input_units,
                         d.output_units, d.scaling_in, d.scaling_out, meta=meta,
                         command=command, overwrite=True, require_train_fit=False)  # fmt: skip


def locate_dataset(recorded: str | os.PathLike[str], dataset: Mapping[str, Any] | None = None,
                   flag: str = "--data") -> Path:  # fmt: skip
    """The data set file a checkpoint records (``metadata["dataset"]["path"]``), found where
    this checkout keeps it: the path as recorded; else, for a path made on another machine
    (absolute, or relative to another folder), its trailing parts under the repository root
    and under the working folder (``/elsewhere/data/torque.h5`` -> ``data/torque.h5``).

    Missing everywhere: a BipedError that says which command builds it (the file's own
    recorded command, ``dataset["attrs"]["command"]``, and how long it took), or that
    ``flag`` takes another file."""
    from biped_mj.files import repository_root

    path = Path(recorded)
    if path.is_file():
        return path
    parts = path.parts[1:] if path.is_absolute() else path.parts
    bases = [b for b in (repository_root(), Path.cwd()) if b is not None]
    for i in range(len(parts)):
        for base in bases:
            cand = base.joinpath(*parts[i:])
            if cand.is_file():
                return cand
    attrs = (dataset or {}).get("attrs") or {}
    how = ""
    if attrs.get("command"):
        took = attrs.get("wall_seconds")
        how = (f"; build it with `{attrs['command']}`"
               + (f" (it took {float(took) / 60:.0f} min where it was made)" if took else ""))
    raise BipedError(f"{Path(*parts[-2:]) if len(parts) > 1 else path}: no such data set file "
                     f"(recorded by the checkpoint as {recorded}){how}, or pass another with "
                     f"{flag}")  # fmt: skip
