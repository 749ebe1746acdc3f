"""Where a batch writes its outputs: a local folder (:class:`FolderSink`: a temporary file
renamed over the final name) or a prefix on a store (:class:`StoreSink`, ``--out
s3://bucket/relayid/``: one PUT per output, atomic on an object store, see
:func:`relayid._store.write_bytes`).  The catalog is always a local SQLite file.

Inputs may be URLs too (``s3://bucket/prefix/``, any fsspec protocol): the objects under an
input prefix are listed once, with their size and ETag (:func:`relayid.batch.plan.discover`);
each task carries its URL and the worker opens the object (:mod:`relayid._store`)."""

from __future__ import annotations

import os

from .._fs import atomic_write, inside
from .._store import is_url, join, list_objects, remove, write_bytes

__all__ = ["FolderSink", "Sink", "StoreSink", "sink_for"]


class FolderSink:
    """Outputs in the local folder ``out`` (every name checked to stay inside it)."""

    def __init__(self, out: str) -> None:
        self.out = out

    def where(self, rel: str) -> str:
        return inside(self.out, rel)

    def write(self, rel: str, data: bytes) -> str:
        target = inside(self.out, rel)

        def _save(tmp: str) -> None:
            with open(tmp, "wb") as f:
                f.write(data)

        atomic_write(target, _save)
        return target

    def remove(self, rel: str) -> None:
        try:
            os.unlink(inside(self.out, rel))
        except OSError:
            pass

    def exists(self, rel: str) -> bool:
        return os.path.isfile(os.path.join(self.out, rel))


class StoreSink:
    """Outputs under the URL prefix ``out``; which exist is known from one listing made when
    the sink is made (and what it writes or removes since)."""

    def __init__(self, out: str) -> None:
        self.out = out.rstrip("/")
        self._have: set[str] | None = None

    def _listing(self) -> set[str]:
        if self._have is None:
            base = self.out + "/"
            try:
                self._have = {
                    o.url[len(base) :] for o in list_objects(self.out) if o.url.startswith(base)
                }
            except Exception:  # (a prefix not there yet: nothing written)
                self._have = set()
        return self._have

    def where(self, rel: str) -> str:
        return join(self.out, rel)

    def write(self, rel: str, data: bytes) -> str:
        target = join(self.out, rel)
        write_bytes(target, data)
        self._listing().add(rel)
        return target

    def remove(self, rel: str) -> None:
        remove(join(self.out, rel))
        self._listing().discard(rel)

    def exists(self, rel: str) -> bool:
        return rel in self._listing()


Sink = FolderSink | StoreSink


def sink_for(out: str) -> Sink:
    return StoreSink(out) if is_url(out) else FolderSink(out)
