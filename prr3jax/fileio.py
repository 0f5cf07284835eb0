"""Reading TOML files and writing a command's output atomically, with errors that name the file.

:class:`UserError` is the base of every error a user's input causes (the commands print its
message and exit with status 2); :class:`OutputError` is one for an output that cannot be written.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["UserError", "OutputError", "read_toml", "write_atomically"]


class UserError(Exception):
    """A user error (bad input, a motion out of the workspace, an unwritable output); the message
    says what and where."""


class OutputError(UserError):
    """The output directory cannot be written."""


def read_toml(path: str | os.PathLike, error: type[Exception], what: str) -> dict:
    """The table of a TOML file, or ``error`` naming the file and why it cannot be read."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML: {exc}") from exc


def write_atomically(out: str | os.PathLike, write: Callable[[Path], Sequence[str]]) -> list[Path]:
    """Run ``write(staging)``, which creates entries (files or directories) in a temporary sibling
    of ``out`` and returns their names, then move each into ``out``. Earlier entries of the same
    names are set aside and restored if any move fails, so a failure or interrupt leaves no
    partial files and earlier results untouched; an ``OSError`` becomes :class:`OutputError`.
    Returns the paths in ``out``."""
    out = Path(os.path.abspath(out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"cannot write to {out}: it is a file, not a directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write to {out}: {_reason(exc)}") from exc
    moved: list[tuple[Path, Path | None]] = []  # (target, its earlier version set aside)
    try:
        names = write(staging)
        out.mkdir(exist_ok=True)
        for name in names:
            moved.append(_move_into_place(staging / name, out / name, staging))
        return [target for target, _ in moved]
    except BaseException as exc:
        _roll_back(moved)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write to {out}: {_reason(exc)}") from exc
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _reason(exc: OSError) -> str:
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"


def _move_into_place(new: Path, target: Path, staging: Path) -> tuple[Path, Path | None]:
    """Rename ``new`` to ``target``, setting an existing ``target`` aside in ``staging``."""
    old = None
    if target.exists():
        old = staging / f"{target.name}.old"
        os.replace(target, old)
    try:
        os.replace(new, target)
    except BaseException:
        if old is not None:
            os.replace(old, target)
        raise
    return target, old


def _roll_back(moved: list[tuple[Path, Path | None]]) -> None:
    """Undo :func:`_move_into_place` calls, newest first: remove the new entry, restore the old."""
    for target, old in reversed(moved):
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target, ignore_errors=True)
        else:
            target.unlink(missing_ok=True)
        if old is not None:
            os.replace(old, target)
