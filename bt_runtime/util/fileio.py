"""The one way the project reads and writes files.

Reading (`open_regular`, `read_bytes`): only a regular file, of at most a bound the caller names. The kind
is checked before the file is opened (opening a FIFO blocks; opening a device may do something), and
again on what was opened (O_NONBLOCK: a path swapped for a FIFO in between does not block either).

Writing: a path is created new or replaces a regular file; a symbolic link, a folder, a device or a FIFO
there is refused. `atomic_open` / `write_atomic` write a temporary file beside the path and rename it over
the path when done (a reader never sees a half-written file, a failed write leaves the old one intact).
`create_stream` is for recordings, which grow while the run goes on and must survive a crash where they
are: it creates a new file (O_EXCL, so it never follows a link or writes into another inode) and renames it
over the path at once. New files follow the umask; a replaced file's permissions are kept.

A refusal is an OSError whose `strerror` says why ("not a regular file (a FIFO)", "larger than 2 MB"), so
that a caller reports it like "No such file or directory", naming the file.
"""

from __future__ import annotations

import datetime
import errno
import os
import secrets
import stat
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, BinaryIO

from .errors import UserError

_KINDS = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _refuse_kind(path: str | Path, mode: int, written: bool) -> None:
    """An OSError unless `mode` (of `path`) is a regular file's."""
    if stat.S_ISREG(mode):
        return
    if stat.S_ISDIR(mode):
        raise OSError(errno.EISDIR, "Is a directory", str(path))
    kind = next((name for test, name in _KINDS if test(mode)), "not a file")
    rule = "; only a regular file or a new path is written" if written else ""
    raise OSError(errno.EINVAL, f"not a regular file ({kind}){rule}", str(path))


def _megabytes(n: int) -> str:
    return f"{n / 2**20:g} MB" if n >= 2**20 else f"{n / 2**10:g} KB"


def open_regular(path: str | Path, limit: int | None = None) -> BinaryIO:
    """`path` opened for reading (binary, buffered) when it is a regular file of at most `limit` bytes (a
    link to one is followed); else an OSError saying why."""
    _refuse_kind(path, os.stat(path).st_mode, written=False)   # before opening: a FIFO would block the open
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        _refuse_kind(path, st.st_mode, written=False)   # what was opened, should the path have changed
        if limit is not None and st.st_size > limit:
            raise OSError(errno.EFBIG, f"larger than {_megabytes(limit)}", str(path))
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | Path, limit: int) -> bytes:
    """The content of the regular file `path`, at most `limit` bytes (a file growing while read included)."""
    with open_regular(path, limit) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise OSError(errno.EFBIG, f"larger than {_megabytes(limit)}", str(path))
    return data


def _existing_mode(path: Path) -> int | None:
    """The permissions of the regular file at `path`, or None for a new path; anything else is refused
    (renaming over it would replace, say, /dev/null with a regular file; a link's target is not written)."""
    try:
        st = path.lstat()
    except FileNotFoundError:
        return None
    _refuse_kind(path, st.st_mode, written=True)
    return stat.S_IMODE(st.st_mode)


def check_writable(path: str | Path) -> None:
    """An OSError when something other than a regular file is at `path` (a link, a folder, a device, a FIFO)."""
    _existing_mode(Path(path))


def _create_beside(path: Path) -> tuple[int, Path]:
    """A new file beside `path` (parents created) with `path`'s permissions when it replaces one: (fd, name)."""
    old_mode = _existing_mode(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    name = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    # O_EXCL: a new inode, never a link's target; the umask applies, as for open()
    fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    if old_mode is not None:
        os.fchmod(fd, old_mode)
    return fd, name


@contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """A file object on a temporary file beside `path` (parents created), renamed over `path` when the
    block ends normally and deleted when it raises. A filesystem error becomes a UserError naming `path`."""
    path = Path(path)
    tmp = None
    try:
        fd, tmp = _create_beside(path)
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)


def write_block(path: str | Path, begin: str, end: str, block: str, command: str) -> None:
    """Put `block` between the markers `begin` and `end` of the text file `path` (a generated part of a
    document), replacing what stood there, or append it with its markers when the file has none; atomic.
    The block opens with what wrote it: `command`, the commit and the date (`provenance`). UserError when
    only one marker is there, or they are in the wrong order."""
    path = Path(path)
    text = check_block(path, begin, end)
    new = f"{begin}\n{provenance(command, path.parent, path)}\n\n{block}\n{end}"
    if begin in text:
        text = text[:text.index(begin)] + new + text[text.index(end) + len(end):]
    else:
        text += ("\n" if text and not text.endswith("\n") else "") + new + "\n"
    write_atomic(path, text)


def check_block(path: str | Path, begin: str, end: str) -> str:
    """The text of `path` ("" when it does not exist yet) if `write_block` can put a block there: both
    markers or neither, in that order; a UserError naming the file otherwise (call it before the work
    whose result goes there, so nothing measured is lost to a bad document)."""
    path = Path(path)
    try:
        text = read_bytes(path, 16 << 20).decode("utf-8") if path.exists() else ""
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read it to write a table into: {getattr(exc, 'strerror', None) or exc}") from None
    if (begin in text) != (end in text) or text.find(begin) > text.find(end):
        raise UserError(f"{path}: the markers {begin!r} and {end!r} must both be there, in that order")
    return text


def provenance(command: str, where: str | Path = ".", written: str | Path | None = None) -> str:
    """`command` at COMMIT, DATE: the line a generated block opens with (COMMIT: `git describe` of the
    checkout `where` is in, "-dirty" when it has changes not committed other than to the document being
    `written`, which the command itself changes; "unknown" outside a checkout)."""
    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", "-C", str(where), *args], capture_output=True, text=True,
                                  timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    commit = git("describe", "--always")
    if commit:
        others = [":/"] + ([f":(exclude){Path(written).resolve()}"] if written is not None else [])
        if git("status", "--porcelain", "--untracked-files=no", "--", *others):
            commit += "-dirty"
    return f"`{command}` at {commit or 'unknown'}, {datetime.date.today().isoformat()}:"


def create_stream(path: str | Path, mode: str = "wb", **kwargs: Any) -> IO[Any]:
    """A new file at `path` to write a recording into as it grows (what is written is there after a crash):
    created beside it and renamed over it at once. An OSError says why not."""
    path = Path(path)
    fd, tmp = _create_beside(path)
    try:
        os.replace(tmp, path)
        return os.fdopen(fd, mode, **kwargs)
    except BaseException:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
