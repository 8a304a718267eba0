"""Files: atomic writes, plain JSON, and the provenance stamped on every artefact.

Atomic: every result is written to a temporary file in the target's directory, flushed to
disk, renamed over the target, and the directory entry is flushed too; a reader never sees a
half-written file, and an interrupted job leaves the old file (or none).
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import hashlib
import json
import math
import os
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError


def _fsync_dir(directory: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be opened
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _writable_ancestor(path: Path, what: str, shown: Path) -> None:
    """Refuse when the nearest existing folder of ``path`` is not a writable directory."""
    target = path
    while not target.exists() and target != target.parent:
        target = target.parent
    if not target.is_dir():
        raise BipedError(f"{what} {shown}: {target} is not a directory")
    if not os.access(target, os.W_OK | os.X_OK):
        raise BipedError(f"{what} {shown}: {target} is not writable")


def check_writable(path: str | Path, what: str = "output") -> Path:
    """Refuse, before any work, an output path that cannot be written: a directory, or a
    parent that is not a directory or not writable. Returns ``path`` as a :class:`Path`."""
    path = Path(path)
    if path.is_dir():
        raise BipedError(f"{what} {path} is a directory, not a file")
    _writable_ancestor(path.parent, what, path)
    return path


def check_writable_dir(path: str | Path, what: str = "output folder") -> Path:
    """Refuse, before any work, an output FOLDER that cannot be written: an existing path that
    is not a directory, or a folder (or its nearest existing ancestor, where it will be
    created) that is not a writable directory. Returns ``path`` as a :class:`Path`."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise BipedError(f"{what} {path} is a file, not a directory")
    _writable_ancestor(path, what, path)
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temp path beside ``path``; on success rename it to ``path``, else delete it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=suffix or path.suffix or ".tmp"
    )
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise
    _fsync_dir(path.parent)


def atomic_write(path: str | Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp_path)`` then atomically move the result to ``path``."""
    with atomic_path(path) as tmp:
        writer(tmp)


def sha256_file(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (hex), read in 1 MiB blocks: the identity of a
    checkpoint or data set in records and resume manifests."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


# ----------------------------------------------------------------------------- JSON


def plain(obj: Any, nonfinite: str = "null", default: Callable[[Any], Any] | None = None) -> Any:
    """A plain-JSON copy of ``obj``: dicts (str keys), lists, str, int, float, bool, None.

    numpy arrays and scalars, tuples, sets, paths, bytes, torch tensors and objects with
    ``to_dict()`` or ``to_attrs()`` are converted; ``nonfinite="null"`` turns NaN and inf into
    None (strict JSON), ``"keep"`` keeps them as floats. Anything else goes to ``default``
    (e.g. ``str``), or raises :class:`TypeError` when there is none.
    """
    if isinstance(obj, dict):
        return {str(k): plain(v, nonfinite, default) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [plain(v, nonfinite, default) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist(), nonfinite, default)
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return None if nonfinite == "null" and not math.isfinite(obj) else obj
    if obj is None or isinstance(obj, str | int | bool):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, bytes):
        return obj.decode("utf-8", errors="replace")
    if hasattr(obj, "detach") and hasattr(obj, "tolist"):  # a torch tensor, without torch
        return plain(obj.detach().cpu().tolist(), nonfinite, default)
    for method in ("to_dict", "to_attrs"):
        if callable(getattr(obj, method, None)):
            return plain(getattr(obj, method)(), nonfinite, default)
    if default is not None:
        return default(obj)
    raise TypeError(f"{type(obj).__name__} is not plain data: {obj!r}")


def read_json(path: str | Path, what: str = "JSON file") -> Any:
    """Parse a JSON file; a missing or malformed file is a :class:`BipedError` naming it."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise BipedError(f"{what} {path}: no such file") from None
    except IsADirectoryError:
        raise BipedError(f"{what} {path} is a directory") from None
    except UnicodeDecodeError:
        raise BipedError(f"{what} {path} is not text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise BipedError(f"{what} {path} is not valid JSON ({e})") from None


def read_number_csv(path: str | Path, text_columns: tuple[str, ...] = ("checkpoint",),
                    ) -> list[dict[str, Any]]:
    """A CSV of numbers (a learning curve: ``curve.csv`` of an RL run, its copies under
    docs/results/rl/), one dict per row: every column parsed as float, an empty cell as NaN,
    but the ``text_columns``, kept as written. A missing file is no rows."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return [{k: (v if k in text_columns else float(v) if v else math.nan)
                 for k, v in r.items()} for r in csv.DictReader(f)]  # fmt: skip


def differences(saved: Any, now: Any, limit: int = 3, width: int = 60) -> str:
    """Where two JSON-like documents differ, for a refused resume: ``"seconds: 3.0 (saved)
    vs 2.0 (now)"``, nested keys dotted (``body.m1``), at most ``limit`` fields and a count of
    the others; each value cut to ``width`` characters. '' when they are equal."""
    found: list[tuple[str, Any, Any]] = []
    missing = object()

    def walk(a: Any, b: Any, key: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            for k in list(a) + [k for k in b if k not in a]:
                walk(a.get(k, missing), b.get(k, missing), f"{key}.{k}" if key else str(k))
        elif a != b:
            found.append((key or "(the whole document)", a, b))

    def shown(v: Any) -> str:
        if v is missing:
            return "absent"
        text = json.dumps(v, default=str, sort_keys=True)
        return text if len(text) <= width else text[: width - 3] + "..."

    walk(saved, now, "")
    parts = [f"{k}: {shown(a)} (saved) vs {shown(b)} (now)" for k, a, b in found[:limit]]
    if len(found) > limit:
        parts.append(f"and {len(found) - limit} more field(s)")
    return ", ".join(parts)


# ----------------------------------------------------------------------------- provenance


def git_commit() -> str:
    """HEAD of the git checkout holding this package, "-dirty" appended if tracked files
    differ from it; "unknown" when that cannot be found (not a checkout, no git, no commit).
    Read-only: never takes the index lock."""
    here = Path(__file__).resolve().parent

    def _git(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["git", "--no-optional-locks", *args], cwd=here,
                              capture_output=True, text=True, timeout=10, check=False)  # fmt: skip

    try:
        head = _git("rev-parse", "--verify", "HEAD")
        if head.returncode != 0 or not head.stdout.strip():
            return "unknown"
        commit = head.stdout.strip()
        st = _git("status", "--porcelain", "--untracked-files=no")
        if st.returncode == 0 and st.stdout.strip():
            commit += "-dirty"
        return commit
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def repository_root() -> Path | None:
    """The source checkout this package runs from (the folder holding ``pyproject.toml``,
    ``biped_mj/`` and ``models/``), or None when it runs from an installed wheel."""
    here = Path(__file__).resolve().parent.parent
    if (here / "pyproject.toml").is_file() and (here / "models").is_dir():
        return here
    return None


#: the package's data folders: the MJCF of the robot and the shipped networks and PID settings
PACKAGE_DATA = ("models", "checkpoints")


def package_data(name: str) -> Path:
    """The folder of the package's data ``name`` (``"models"``: the MJCF; ``"checkpoints"``:
    the shipped networks, their selection records and the PID settings), the one lookup for
    both: ``biped_mj/<name>/`` in an installed wheel (pyproject.toml maps the repository's
    folder there), else ``<name>/`` at the top of the source checkout this package runs from
    (an editable install, or the checkout on the path).

    Raises:
        FileNotFoundError: neither exists (an installation without its data).
    """
    if name not in PACKAGE_DATA:
        raise ValueError(f"package data is one of {PACKAGE_DATA}, got {name!r}")
    here = Path(__file__).resolve().parent
    installed = here / name
    if installed.is_dir():
        return installed
    root = repository_root()
    if root is not None and (root / name).is_dir():
        return root / name
    raise FileNotFoundError(f"biped-mj's {name}/ folder is missing: neither {installed} (an "
                            f"installed wheel) nor {here.parent / name} (a source checkout); "
                            "reinstall biped-mj")  # fmt: skip


def shown_path(path: str | os.PathLike[str]) -> str:
    """A path as committed files and reports name it: relative to the repository root when it
    lies inside the checkout, else relative to the working folder when inside it, else as
    given. No absolute path of the machine that made a file gets into the file this way."""
    p = Path(path)
    resolved = p.resolve()
    for base in (repository_root(), Path.cwd().resolve()):
        if base is not None:
            try:
                return resolved.relative_to(base).as_posix()
            except ValueError:
                pass
    return p.as_posix()


def _shown_argument(arg: str) -> str:
    """An argument of a recorded command, an absolute path (``/x/data/torque.h5`` or
    ``--data=/x/data/torque.h5``) shown as :func:`shown_path` shows it."""
    head, value = "", arg
    if arg.startswith("-") and "=" in arg:
        head, value = arg.split("=", 1)
        head += "="
    return head + shown_path(value) if value.startswith("/") else arg


def command_line(argv: list[str] | None = None) -> str:
    """The ``biped-mj ...`` command of this process, shell-quoted ("" when not run from one).
    An absolute path among its arguments is named as committed files name it (relative to the
    repository root or the working folder when inside them: :func:`shown_path`)."""
    argv = sys.argv if argv is None else argv
    if not argv:
        return ""
    prog = Path(argv[0]).name
    head = ["biped-mj"] if prog in ("biped-mj", "__main__.py") else [prog]
    return shlex.join(head + [_shown_argument(a) for a in argv[1:]])


def provenance(**extra: Any) -> dict[str, Any]:
    """What made an artefact: package version, git commit, command line, UTC time, and
    ``extra`` (e.g. ``physics`` mode). Stamped on every result file, data set and checkpoint."""
    from biped_mj import __version__

    return {
        "package": f"biped-mj {__version__}",
        "version": __version__,
        "git_commit": git_commit(),
        "command": command_line(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        **plain(extra),
    }
