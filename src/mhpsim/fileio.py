"""Reading user files and writing outputs safely (docs/model.md "Limits").

* :func:`read_text`: a user's text file (shape, controller, waypoints, study) with a size
  limit, one-line errors for missing, unreadable, binary or oversized files;
* :func:`check_output`: an output path is checked before any work starts (not empty, a
  known extension, an existing directory to write into);
* :func:`atomic_output`: outputs are written to a temporary file beside the target and
  renamed on success, so a failing command never touches an existing file.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from mhpsim.errors import MhpsimError

#: Largest user text file read (shape, controller, study, waypoint files), bytes.
MAX_TEXT_FILE = 64 << 20


def read_text(path, what: str, limit: int = MAX_TEXT_FILE) -> str:
    """The text of a user's file; :class:`MhpsimError` naming it when it cannot be used."""
    if not str(path).strip():
        raise MhpsimError(f"{what}: empty path")
    p = Path(path)
    try:
        if p.is_dir():
            raise MhpsimError(f"{what} {str(path)!r} is a directory, not a file")
        size = p.stat().st_size
        if size > limit:
            raise MhpsimError(f"{what} {str(path)!r} is {size:,} bytes; at most {limit:,} are read")
        data = p.read_bytes()
    except OSError as e:
        raise MhpsimError(f"cannot read {what} {str(path)!r}: {e.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MhpsimError(f"{what} {str(path)!r} is not UTF-8 text") from None
    if "\x00" in text:
        raise MhpsimError(f"{what} {str(path)!r} is not a text file (it contains NUL bytes)")
    return text


def check_output(path, what: str, suffixes: tuple[str, ...] = ()) -> Path:
    """A writable output path with one of ``suffixes`` (e.g. ``(".png", ".svg")``), checked
    before the work starts."""
    if path is None or not str(path).strip():
        raise MhpsimError(f"{what}: empty output path")
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise MhpsimError(f"{what} {str(path)!r}: the file name must end in {' or '.join(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise MhpsimError(f"{what} {str(path)!r}: directory {str(parent)!r} does not exist")
    if p.is_dir():
        raise MhpsimError(f"{what} {str(path)!r} is a directory")
    if not os.access(parent, os.W_OK):
        raise MhpsimError(f"{what} {str(path)!r}: directory {str(parent)!r} is not writable")
    return p


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path`` (same suffix); rename it onto ``path`` when the
    block succeeds, remove it when the block fails: an existing file is never touched by a
    failure."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=p.suffix, dir=parent)
    except OSError as e:
        raise MhpsimError(f"cannot write {str(path)!r}: {e.strerror}") from None
    os.close(fd)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)                # as an ordinary new file, not mkstemp's 0600
    try:
        yield Path(tmp)
        try:
            os.replace(tmp, p)
        except OSError as e:
            raise MhpsimError(f"cannot write {str(path)!r}: {e.strerror}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
