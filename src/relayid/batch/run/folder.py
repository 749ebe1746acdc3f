"""The output folder and the catalog's place: the lock, the catalog's location, the checks that
``--out`` may be written, and the clean-up of what a killed run left."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager

from ..._store import is_url
from ..._store import join as _url_join
from ...catalog import CATALOG_NAME, Catalog
from ...errors import BatchError, ConfigError
from ..plan import (
    LOCK_NAME,
    OUT_FILES,
    OUT_FOLDERS,
)

_LOCK_NAME = LOCK_NAME


@contextmanager
def _lock(out: str, name: str = _LOCK_NAME) -> Iterator[None]:
    path = os.path.join(out, name)
    # O_NOFOLLOW: a symlink put there since the check is not followed (ELOOP)
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as err:
        raise BatchError(f"{path}: cannot open the lock file ({err.strerror or err})") from None
    f = os.fdopen(fd, "a+")
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no lock
            yield
            return
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise BatchError(f"{out}: another relayid batch is writing here") from None
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    finally:
        f.close()


def _clean_tmp(*dirs: str) -> None:
    """Remove temporary files a killed run left behind (we hold the lock: none is live)."""
    for d in dirs:
        try:
            names = os.listdir(d)
        except OSError:
            continue
        for n in names:
            if n.startswith(".tmp-"):
                try:
                    os.unlink(os.path.join(d, n))
                except OSError:
                    pass


def _open_catalog(stack: ExitStack, out: str, state: str, cat_path: str) -> Catalog:
    """Check a local ``out``'s entries and make its ``reports/``, take the lock beside the
    catalog, open the catalog, and clear what a killed run left in ``out``."""
    reports_dir = None if is_url(out) else _reports_dir(out)
    stack.enter_context(_lock(state, _lock_name(cat_path)))
    cat: Catalog = stack.enter_context(Catalog(cat_path))
    if reports_dir is not None:
        _clean_tmp(out, reports_dir)
    return cat


def _state(out: str, catalog: str | os.PathLike[str] | None) -> tuple[str, str]:
    """The local folder of the batch's lock and the catalog's path: ``out`` and
    ``out/catalog.sqlite``; ``--catalog PATH``'s folder and PATH; for ``out`` on a store (no
    ``--catalog``) ``~/.cache/relayid/stores/<name>-<hash>/catalog.sqlite``."""
    import hashlib

    from ..plan import _safe

    if catalog is not None:
        path = os.path.abspath(os.fspath(catalog))
        if os.path.isdir(path):
            raise ConfigError(f"{path}: --catalog is a folder; give the catalog's file name")
    elif is_url(out):
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        digest = hashlib.sha256(out.encode()).hexdigest()[:8]
        tag = _safe(out.split("://", 1)[-1], 60) + "-" + digest
        path = os.path.join(base, "relayid", "stores", tag, CATALOG_NAME)
    else:
        return out, os.path.join(out, CATALOG_NAME)
    folder = os.path.dirname(path)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as err:
        raise BatchError(f"{folder}: cannot make the catalog's folder ({err.strerror})") from None
    return folder, path


def _lock_name(cat_path: str) -> str:
    """The lock file beside a catalog: the usual name for ``catalog.sqlite``, else one per
    catalog file (two catalogs in one folder do not lock each other out)."""
    base = os.path.basename(cat_path)
    return _LOCK_NAME if base == CATALOG_NAME else f".{base}.lock"


def _check_writable(out: str) -> None:
    """Create ``out`` and write a file there, before any work (a read-only ``--out`` was a
    PermissionError traceback from the lock file or ``reports/``).

    Raises
    ------
    BatchError
        One line naming the folder and the reason.
    """
    import tempfile

    try:
        os.makedirs(out, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".relayid-probe-", dir=out)
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise BatchError(
            f"{out}: cannot write the output folder ({err.strerror or err}); give a --out "
            "relayid may write in"
        ) from None


def _check_store_writable(out: str) -> None:
    """Put and delete a probe object under ``out`` before any work (a missing bucket, no
    access, no s3fs: one line).

    Raises
    ------
    BatchError, MissingExtraError
    """
    from ..._store import remove, write_bytes

    probe = _url_join(out, f".relayid-probe-{os.getpid()}")
    try:
        write_bytes(probe, b"")
    except OSError as err:
        raise BatchError(f"{err}; give a --out relayid may write in") from None
    remove(probe)


def _check_out_entries(out: str) -> None:
    """Refuse a symlink (or a FIFO, a device) where the batch writes inside ``out``: the
    catalog, the lock file, ``figures/`` pointing elsewhere would be written through."""
    for name in OUT_FILES + OUT_FOLDERS:
        p = os.path.join(out, name)
        if os.path.islink(p):
            raise BatchError(
                f"{p}: is a symlink to {os.readlink(p)}; relayid writes only inside --out"
                " (remove it)"
            )
        if not os.path.lexists(p):
            continue
        mode = os.lstat(p).st_mode
        ok = stat.S_ISDIR(mode) if name in OUT_FOLDERS else stat.S_ISREG(mode)
        if not ok:
            what = "not a folder" if name in OUT_FOLDERS else "not a regular file"
            raise BatchError(f"{p}: is {what}; relayid writes only its own files here (remove it)")


def _reports_dir(out: str) -> str:
    """``out/reports``, created; refused when it is a symlink or not a folder (as is any other
    symlink where the batch writes, :func:`_check_out_entries`)."""
    _check_out_entries(out)
    reports_dir = os.path.join(out, "reports")
    if os.path.islink(reports_dir) or (
        os.path.lexists(reports_dir) and not os.path.isdir(reports_dir)
    ):
        what = (
            f"a symlink to {os.readlink(reports_dir)}"
            if os.path.islink(reports_dir)
            else ("not a folder")
        )
        raise BatchError(f"{reports_dir}: is {what}; relayid writes only inside --out (remove it)")
    os.makedirs(reports_dir, exist_ok=True)
    return reports_dir
