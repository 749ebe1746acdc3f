"""Atomic file writing: nothing half-written is ever left under the final name; and paths kept
inside an output folder (:func:`inside`)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable

__all__ = ["atomic_write", "atomic_write_text", "check_target", "check_not_input", "inside"]


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` with a temporary path in the target's folder, fsync it, then rename
    it over ``path`` (atomic on POSIX and Windows).  On any error the temporary file is removed
    and ``path`` is untouched."""
    p = os.fspath(path)
    d = os.path.dirname(os.path.abspath(p))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix="-" + os.path.basename(p), dir=d)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""

    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)

    atomic_write(path, _w)


def check_target(path: str | os.PathLike[str], what: str, example: str) -> None:
    """Refuse a target of ``what`` (``"report"``, ``"page"``) that relayid must not replace: a
    folder, a symlink, a device or a FIFO (the file is renamed into place, which would replace
    the link or device itself).  A path that does not exist yet is fine.

    Raises
    ------
    ConfigError
        One line naming the path and the reason (``example``: a file name to suggest).
    """
    import stat

    from .errors import ConfigError

    p = os.fspath(path)
    if os.path.islink(p):
        raise ConfigError(f"{p}: is a symbolic link; relayid writes {what}s to regular files")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        return  # a new file (its folder is made if need be)
    except OSError as err:
        raise ConfigError(f"{p}: cannot write the {what} ({err.strerror or err})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{p}: is a folder; give the {what}'s file name{example}")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{p}: is not a regular file; relayid does not replace it")


def check_not_input(
    target: str | os.PathLike[str], source: str | os.PathLike[str], what: str
) -> None:
    """Refuse a target of ``what`` that is the input ``source`` itself (the same file, by any
    name or link) or lies inside it (a ROS 2 bag folder, given as the folder or as its
    ``metadata.yaml``): relayid never writes over or into what it reads.

    Raises
    ------
    ConfigError
        One line naming the target, the input and the reason.
    """
    from .errors import ConfigError

    t, s = os.fspath(target), os.fspath(source)
    rt, rs = os.path.realpath(t), os.path.realpath(s)
    folder = None
    if os.path.isdir(rs):
        folder = rs
    elif os.path.basename(rs) == "metadata.yaml":
        folder = os.path.dirname(rs)
    if folder is not None and (rt == folder or rt.startswith(folder.rstrip(os.sep) + os.sep)):
        raise ConfigError(
            f"{t}: is inside the input bag folder {s}; relayid does not write the {what} into"
            " an input (give a path outside it)"
        )
    same = rt == rs
    if not same:
        try:
            same = os.path.samefile(t, s)  # a hard link to the input
        except OSError:
            same = False
    if same:
        raise ConfigError(
            f"{t}: is the input {s}; relayid never writes the {what} over an input"
            " (give another file name)"
        )


def inside(out: str, rel: str) -> str:
    """``out/rel``, refusing anything that would land outside ``out``."""
    full = os.path.abspath(os.path.join(out, rel))
    base = os.path.abspath(out)
    if os.path.commonpath([full, base]) != base or full == base:
        from .errors import BatchError

        raise BatchError(f"{rel}: a report path outside {out}")
    return full
