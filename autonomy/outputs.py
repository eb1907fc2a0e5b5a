"""Output paths checked before any work starts: a folder that exists or can be made, a file
name that is not a folder, and, for pictures, a format the writer knows.

A mission that flies for an hour must not lose its results to a typo in ``--plot``: the
command line calls :func:`check_output` for every output it was given before it loads a plume
or flies a tick.
"""

from __future__ import annotations

import os
from pathlib import Path

from autonomy.errors import UserError

#: picture formats matplotlib writes (by file suffix)
PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp", "pgf")


def check_output(path: str | Path, what: str, option: str, formats: tuple[str, ...] | None = None) -> Path:
    """Check that ``path`` can be written (its folder exists or can be created and takes a new
    file, it is not a folder) and, when ``formats`` is given, that its suffix is one of them.
    Leaves nothing behind.

    ``what`` says what the file is ("the summary"), ``option`` the option that named it.
    Raises UserError naming the option and the path.
    """
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise UserError(f"{option} {str(path)!r}: expected a file name for {what}")
    if p.is_dir():
        raise UserError(f"{option} {p}: is a folder; expected a file name for {what}")
    if formats is not None:
        suffix = p.suffix.lower().lstrip(".")
        if suffix not in formats:
            raise UserError(f"{option} {p}: unknown format {p.suffix or '(no suffix)'!r} for {what}; "
                            f"use one of: {', '.join('.' + f for f in formats)}")
    _check_folder(p.parent if str(p.parent) else Path("."), f"{option} {p}: cannot write {what}")
    if p.exists() and not os.access(p, os.W_OK):
        raise UserError(f"{option} {p}: cannot write {what}: the file is not writable")
    return p


def check_output_folder(path: str | Path, what: str, option: str) -> Path:
    """Check that files can be written into the folder ``path`` (it exists or can be created, and
    is not a file). Creates nothing. Raises UserError naming the option and the path."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{option} {p}: is a file; expected a folder for {what}")
    _check_folder(p, f"{option} {p}: cannot write {what}")
    return p


def _check_folder(folder: Path, said: str) -> None:
    """``folder``, or the nearest of its parents that exists, takes a new file; UserError starting
    with ``said`` if not. Writes a probe file and removes it: the permission bits do not tell (a
    root process passes every access check, yet /proc or a read-only mount refuse a new file)."""
    import tempfile

    ancestor = folder
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"{said}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise UserError(f"{said}: folder {ancestor} is not writable")
    try:
        fd, name = tempfile.mkstemp(prefix=".nestsearch-probe-", dir=ancestor)
    except OSError as e:
        raise UserError(f"{said}: folder {ancestor} refuses new files ({e.strerror or e})") from None
    os.close(fd)
    os.unlink(name)


def make_parent(path: str | Path, what: str) -> Path:
    """Create the folder of ``path`` (and its parents); UserError when that fails."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"{p}: cannot create the folder for {what}: {e.strerror}") from None
    return p
