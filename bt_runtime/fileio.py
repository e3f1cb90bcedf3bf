"""Atomic file writes: a reader never sees a half-written file, a failed write leaves the old one intact."""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from .errors import UserError


@contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs) -> Iterator[IO]:
    """A file object on a temporary file beside `path` (parents created), renamed over `path` when the
    block ends normally and deleted when it raises. A filesystem error becomes a UserError naming `path`."""
    path = Path(path)
    tmp = None
    try:
        old_mode = _existing_mode(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        name = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies, as for open()
        tmp = name
        if old_mode is not None:
            os.fchmod(fd, old_mode)
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise


def _existing_mode(path: Path) -> int | None:
    """The permissions of the regular file at `path`, or None for a new path. Anything else (a device,
    a FIFO, a folder) is refused: renaming over it would replace, say, /dev/null with a regular file."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    if stat.S_ISDIR(st.st_mode):
        raise UserError(f"cannot write {path}: Is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise UserError(f"cannot write {path}: not a regular file (only a regular file or a new path is replaced)")
    return stat.S_IMODE(st.st_mode)


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)
