"""Output files that are whole or absent: path checks before the work, atomic writes after it.

Every file the package writes (.npz, .png, .md, .json) goes to a temporary
name in the destination folder and is moved into place with :func:`os.replace`,
which is atomic on one file system: an interrupted run leaves the old file or
the new one, never half of one.  :func:`check_output_file` and
:func:`check_output_dir` are called by the commands *before* any computation,
so that an unwritable path is refused in a second, not after an hour of work.
:func:`staged_tree` writes a set of files into a staging folder and moves them
into place only when all of them are written.

This module depends on nothing else of the project (the bottom layer).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

#: the figure formats the commands write (matplotlib infers the format from the suffix)
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")

__all__ = ["FIGURE_SUFFIXES", "OutputError", "check_output_file", "check_output_dir", "atomic_write",
           "atomic_write_text",
           "save_figure", "staged_tree"]


class OutputError(ValueError):
    """An output path that cannot be written: named with the option that gave it."""


def _writable_folder(folder: Path, option: str, shown: str) -> None:
    """``folder`` exists as a writable directory, or can be made (its nearest existing ancestor is one)."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{option}: {shown!r} cannot be written: {str(probe)!r} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: {shown!r} cannot be written: no write permission in {str(probe)!r}")


def check_output_file(path: str | Path, option: str, suffix: str | tuple[str, ...] | None = None) -> Path:
    """Check, before any work, that ``path`` can be written as a file; return it as a Path.

    The path must be non-empty and not a folder, and its folder must exist or be creatable
    and be writable.  With ``suffix`` (e.g. ``".png"``), a path without that suffix is an
    error (so the file written is the file named).
    """
    text = str(path)
    if not text.strip():
        raise OutputError(f"{option}: an empty path; give a file name")
    target = Path(text)
    if target.is_dir() or text.endswith(("/", os.sep)):
        raise OutputError(f"{option}: {text!r} is a folder; give a file name")
    allowed = (suffix,) if isinstance(suffix, str) else suffix
    if allowed is not None and target.suffix.lower() not in allowed:
        raise OutputError(f"{option}: {text!r} must end in {' or '.join(allowed)} (the file written is the "
                          "file named)")
    _writable_folder(target.parent if str(target.parent) else Path("."), option, text)
    if target.exists() and not os.access(target, os.W_OK):
        raise OutputError(f"{option}: {text!r} exists and is not writable")
    return target


def check_output_dir(path: str | Path, option: str) -> Path:
    """Check, before any work, that ``path`` is a writable folder or can be made one."""
    text = str(path)
    if not text.strip():
        raise OutputError(f"{option}: an empty path; give a folder")
    target = Path(text)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{option}: {text!r} is a file; give a folder")
    _writable_folder(target, option, text)
    return target


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path`` (same suffix), then move it into place.

    The temporary file keeps ``path``'s suffix, so writers that infer the format from it
    (matplotlib's ``savefig``) behave as for ``path``; on any exception it is removed.  The file
    gets the permissions an ordinary ``open(path, "w")`` would give (0666 less the umask), not the
    private 0600 of a temporary file.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return target


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def save_figure(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """Save a matplotlib figure to ``path`` atomically (laid out tight; the caller closes it)."""
    fig.tight_layout()
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi))


@contextlib.contextmanager
def staged_tree(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder; on success move everything in it into ``out``, else discard it.

    Files written into the staging folder replace their namesakes in ``out``; folders are
    merged file by file, so files of ``out`` that this run did not write (another document's
    figures in a shared ``figures`` folder) are kept.  Nothing in ``out`` changes until the
    block ends without an exception.
    """
    target = Path(out)
    target.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=target))
    try:
        yield staging
        _move_into(staging, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _move_into(source: Path, target: Path) -> None:
    """Move every file under ``source`` to the same place under ``target`` (replacing namesakes)."""
    for item in sorted(source.iterdir()):
        destination = target / item.name
        if item.is_dir() and destination.is_dir():
            _move_into(item, destination)
        else:
            if destination.is_dir():
                shutil.rmtree(destination)
            os.replace(item, destination)
