"""Output files: checked before any work, written whole or not at all, never through a link.

Every command checks its output paths and formats first (:func:`check_file`,
:func:`check_folder`), so a bad path fails in one line before an episode or a batch runs.
Files are then written by :func:`write_atomically`: into a temporary file beside the target,
renamed over it when complete. So an error leaves nothing half-written, and an existing
symbolic link at the target is replaced, never followed: a results folder cannot be made to
overwrite a file elsewhere.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

FIGURE_FORMATS = (".png", ".svg", ".pdf")


class OutputError(ValueError):
    """An output path or format that cannot be written; one line for the user."""


def check_folder(folder: Path, option: str, named: Path | None = None) -> Path:
    """Check that ``folder`` is, or can be created as, a writable directory.

    Parameters
    ----------
    folder : Path
    option : str
        The command-line option that named it, for the message (empty: an argument).
    named : Path, optional
        What the option named, if not ``folder`` itself (a file in it).

    Raises
    ------
    OutputError
        Some part of it is a file (or a dangling link), or the nearest existing folder
        cannot be written.
    """
    label = _label(option, named if named is not None else folder)
    probe = folder
    while not probe.exists():
        if probe.is_symlink():
            raise OutputError(f"{label}: {probe} is a broken symbolic link")
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{label}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{label}: {probe} is not writable")
    return folder


def check_file(path: Path, option: str, formats: Sequence[str] = ()) -> Path:
    """Check an output file path before any work.

    Parameters
    ----------
    path : Path
    option : str
        The option that named it, for the message (empty: an argument).
    formats : sequence of str
        Allowed suffixes (lower case, with the dot); empty: any.

    Raises
    ------
    OutputError
        Unknown format, a directory at ``path``, or a folder that cannot hold it.
    """
    suffix = path.suffix.lower()
    label = _label(option, path)
    if formats and suffix not in formats:
        raise OutputError(f"{label}: unknown format {suffix or '(no suffix)'} "
                          f"(expected {', '.join(formats)})")
    if path.is_dir():
        raise OutputError(f"{label}: is a directory")
    check_folder(path.parent, option, named=path)
    return path


def _label(option: str, path: Path) -> str:
    return f"{option} {path}" if option else str(path)


def write_atomically(path: Path, write: Callable[[Path], object]) -> Path:
    """Have ``write`` fill a temporary file beside ``path``, then rename it to ``path``.

    The temporary name keeps ``path``'s suffix (writers that infer the format from it work).
    An existing file or symbolic link at ``path`` is replaced, never followed; if ``write``
    raises, the temporary file is removed and ``path`` is left as it was.

    Raises
    ------
    OSError
        The folder cannot be made, or the file not written there: its ``filename`` is
        ``path``, never the temporary file's name (which the user never asked for).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.stem[:40]}.", suffix=path.suffix,
                                    dir=path.parent)
    except OSError as exc:
        raise _naming(exc, path) from None
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp's 0600 would hide results from others
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _naming(exc, path) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _naming(exc: OSError, path: Path) -> OSError:
    """``exc`` as an error of the same type about ``path`` (its temporary name replaced)."""
    if exc.errno is None:
        return exc
    return type(exc)(exc.errno, exc.strerror, str(path))


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_atomically`)."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
