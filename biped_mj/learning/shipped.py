"""The shipped networks and PID settings, by name: ``position`` is the shipped ``position.pt``.

The repository's ``checkpoints/`` folder (in an installed wheel ``biped_mj/checkpoints/``,
:func:`biped_mj.files.package_data`) holds the selected networks (``NAME.pt``, with their
selection records ``NAME.json``), the candidates (``candidates/NAME.pt``) and the PID settings
(``pid.json``, ``pid_limit.json``, ``pid_limit_d9.json``). Wherever a checkpoint or a PID
settings file is asked for (``--checkpoint``, ``--replacement``, ``--pid-json``, the Python
API), :func:`resolve_shipped` takes a path, which stands for itself whenever it exists, or a
shipped name::

    position  torque  pid_replacement  torque_limit_l2-0.05  candidates/torque_c3_...
    pid  pid_limit  pid_limit_d9         (PID settings, kind "pid")

A shipped file is returned relative to the working folder when it lies inside it (in the
repository's root ``position`` is ``checkpoints/position.pt``, the very path a user would type,
so the result files and resume checks name it alike), else as an absolute path.
"""

from __future__ import annotations

import os
from pathlib import Path

from biped_mj.files import package_data

#: what a shipped name stands for: a network (``NAME.pt``) or PID settings (``NAME.json``)
KINDS = {"network": ".pt", "pid": ".json"}


def shipped_dir() -> Path:
    """The folder of the shipped networks (``checkpoints/``, or the wheel's copy of it)."""
    return package_data("checkpoints")


def networks_folder(path: str | os.PathLike[str] | None = None) -> Path:
    """A folder of networks named as the shipped ones (``torque.pt``, ``position.pt``,
    ``pid.json``, ...): ``path`` when given; by default ``checkpoints/`` of the working folder
    when there is one (in the repository's root: the shipped folder, by the same path), else
    the shipped folder, so that a default works from anywhere."""
    if path is not None:
        return Path(path)
    here = Path("checkpoints")
    return here if here.is_dir() else _as_shown(shipped_dir())


def shipped_names(kind: str = "network") -> list[str]:
    """The names of the shipped files of ``kind``: networks (``NAME.pt`` and
    ``candidates/NAME.pt``), or PID settings (the ``NAME.json`` that are no network's
    selection record)."""
    _suffix(kind)
    d = shipped_dir()
    if kind == "network":
        files = sorted(d.glob("*.pt")) + sorted(d.glob("candidates/*.pt"))
    else:
        files = [p for p in sorted(d.glob("*.json")) if not p.with_suffix(".pt").exists()]
    return [p.relative_to(d).with_suffix("").as_posix() for p in files]


def shipped_file(name: str | os.PathLike[str], kind: str = "network") -> Path | None:
    """The shipped file of ``kind`` called ``name`` (with or without its suffix), None when
    there is none; relative to the working folder when it lies inside it."""
    suffix, text = _suffix(kind), os.fspath(name)
    stem = text[: -len(suffix)] if text.endswith(suffix) else text
    if not stem or stem not in shipped_names(kind):
        return None
    return _as_shown(shipped_dir() / f"{stem}{suffix}")


def resolve_shipped(path: str | os.PathLike[str], kind: str = "network",
                    flag: str | None = None) -> Path:  # fmt: skip
    """``path`` itself when it exists, else the shipped file of ``kind`` of that name.

    Raises:
        FileNotFoundError: neither; one line naming ``path`` (after ``flag``, the option that
            gave it, when given) and listing the shipped names.
    """
    p = Path(path)
    if p.exists():
        return p
    found = shipped_file(path, kind)
    if found is not None:
        return found
    what = "network" if kind == "network" else "PID settings"
    head = f"{flag} {os.fspath(path)}" if flag else os.fspath(path)
    raise FileNotFoundError(f"{head}: no such file or directory, nor shipped {what} of that "
                            f"name (shipped: {', '.join(shipped_names(kind))})")  # fmt: skip


def _suffix(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {tuple(KINDS)}, got {kind!r}")
    return KINDS[kind]


def _as_shown(path: Path) -> Path:
    """``path`` relative to the working folder when it lies inside it, else as it is."""
    try:
        return path.relative_to(Path.cwd().resolve())
    except ValueError:
        return path

