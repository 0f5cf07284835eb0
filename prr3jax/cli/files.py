"""Reading TOML files and writing a command's output atomically, with errors that name the file.

:class:`OutputError` is the :class:`~prr3jax.core.errors.UserError` (exit status 2) for an output
that cannot be written.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import tempfile
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path

from ..core.errors import UserError

__all__ = [
    "OutputError",
    "read_toml",
    "write_atomically",
    "write_file_atomically",
    "installed_outputs",
    "discard_staging",
    "current_umask",
]


class OutputError(UserError):
    """The output directory cannot be written."""


def read_toml(path: str | os.PathLike, error: type[Exception], what: str) -> dict:
    """The table of a TOML file, or ``error`` naming the file and why it cannot be read."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a byte-order mark is no TOML
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML: {exc}") from exc


def write_atomically(out: str | os.PathLike, write: Callable[[Path], Sequence[str]]) -> list[Path]:
    """Run ``write(staging)``, which creates entries (files or directories) in a temporary sibling
    of ``out`` and returns their names, then put them in place all at once: the staging folder
    takes the place of ``out`` (``out`` renamed aside, the staging folder renamed to ``out``, the
    old folder deleted), with the entries of ``out`` that ``write`` did not produce carried over.
    So a failure or interrupt leaves no partial files and earlier results untouched, and two runs
    writing the same ``out`` leave one run's complete set, never a mix: the swaps of runs sharing a
    parent folder are serialised by a lock on it, and SIGINT is held back while a swap is under
    way. Where ``out`` holds the working directory (``--out .``) the entries are moved in one at a
    time instead (earlier ones set aside and restored if a move fails). An ``OSError`` becomes
    :class:`OutputError`. Returns the paths in ``out``."""
    out = Path(os.path.abspath(out))
    if out.is_symlink():  # swap the folder the link points to, keep the link
        out = Path(os.path.realpath(out))
    if _is_other_than_folder(out):
        raise OutputError(f"cannot write to {out}: it is a file, not a directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write to {out}: {_reason(exc)}") from exc
    _STAGING.add(staging)
    try:
        names = list(write(staging))
        with _interrupts_held(), _locked(out.parent):
            if _holds_working_directory(out):
                _install_entries(staging, out, names)
            else:
                _swap_folders(staging, out, names)
            _INSTALLED.append(out)
        return [out / name for name in names]
    except OSError as exc:
        raise OutputError(f"cannot write to {out}: {_reason(exc)}") from exc
    finally:
        _STAGING.discard(staging)
        shutil.rmtree(staging, ignore_errors=True)


def write_file_atomically(path: str | os.PathLike, text: str) -> Path:
    """Write one file whole or not at all: ``text`` goes to a temporary sibling of ``path``, which
    then takes its place in one rename (SIGINT held back meanwhile); an earlier file keeps its
    permissions, a new one gets the umask's. An ``OSError`` becomes :class:`OutputError`."""
    path = Path(os.path.abspath(path))
    if path.is_dir():
        raise OutputError(f"cannot write to {path}: it is a directory, not a file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"cannot write to {path}: {_reason(exc)}") from exc
    staging = Path(name)
    _STAGING.add(staging)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            stream.write(text)
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except FileNotFoundError:
            mode = 0o666 & ~current_umask()
        os.chmod(staging, mode)
        with _interrupts_held():
            os.replace(staging, path)
            _INSTALLED.append(path)
        return path
    except OSError as exc:
        raise OutputError(f"cannot write to {path}: {_reason(exc)}") from exc
    finally:
        _STAGING.discard(staging)
        staging.unlink(missing_ok=True)


def _is_other_than_folder(out: Path) -> bool:
    """Whether ``out`` exists and is not a folder, from one ``stat``: another writer may be
    swapping ``out`` meanwhile (not locked here), and ``exists()`` then ``is_dir()`` could see it
    before and after it is renamed aside, and call a folder a file."""
    try:
        return not stat.S_ISDIR(os.stat(out).st_mode)
    except OSError:  # absent, or unreachable (the steps after say why)
        return False


#: Outputs put in place by :func:`write_atomically` (folders) and :func:`write_file_atomically`
#: (files) in this process, in order; and the staging folders and files of the writes under way
#: (the command line removes them when interrupted).
_INSTALLED: list[Path] = []
_STAGING: set[Path] = set()


def installed_outputs() -> tuple[Path, ...]:
    """The outputs (folders, files) put in place in this process, in order."""
    return tuple(_INSTALLED)


def discard_staging() -> None:
    """Remove the staging folders and files of writes under way (for an interrupt handler that
    exits)."""
    for staging in list(_STAGING):
        if staging.is_dir():
            shutil.rmtree(staging, ignore_errors=True)
        else:
            staging.unlink(missing_ok=True)


@contextlib.contextmanager
def _interrupts_held():
    """Hold SIGINT back (it is delivered on leaving) where this thread may block signals."""
    try:
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    except (AttributeError, OSError, ValueError):  # no pthread_sigmask on this platform
        blocked = None
    try:
        yield
    finally:
        if blocked is not None and signal.SIGINT not in blocked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@contextlib.contextmanager
def _locked(folder: Path):
    """An exclusive ``flock`` on ``folder`` itself (nothing is created; a no-op without flock)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # a file system without locks (some network mounts): swap unlocked
            pass
        yield
    finally:
        os.close(fd)  # releases the lock


def _holds_working_directory(out: Path) -> bool:
    try:
        cwd = Path(os.getcwd()).resolve()
    except OSError:
        return False
    return cwd == out.resolve() or out.resolve() in cwd.parents


def _swap_folders(staging: Path, out: Path, names: Sequence[str]) -> None:
    """Put ``staging`` in the place of ``out`` (see :func:`write_atomically`); undone on failure."""
    if not out.exists():
        os.chmod(staging, 0o777 & ~current_umask())
        os.rename(staging, out)
        return
    carried = []
    try:
        for entry in sorted(set(os.listdir(out)) - set(names)):
            os.rename(out / entry, staging / entry)
            carried.append(entry)
        os.chmod(staging, stat.S_IMODE(os.stat(out).st_mode))
        aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        try:
            os.rename(out, aside / "out")
            try:
                os.rename(staging, out)
            except BaseException:
                os.rename(aside / "out", out)
                raise
        except BaseException:
            os.rmdir(aside)
            raise
    except BaseException:
        for entry in reversed(carried):
            os.rename(staging / entry, out / entry)
        raise
    shutil.rmtree(aside, ignore_errors=True)


def current_umask() -> int:
    """The process's file mode creation mask (read without changing it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _install_entries(staging: Path, out: Path, names: Sequence[str]) -> None:
    """Move each entry into ``out``; earlier entries of the same names are set aside and restored
    if any move fails."""
    moved: list[tuple[Path, Path | None]] = []  # (target, its earlier version set aside)
    try:
        out.mkdir(exist_ok=True)
        for name in names:
            moved.append(_move_into_place(staging / name, out / name, staging))
    except BaseException:
        _roll_back(moved)
        raise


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
