"""Where a batch writes its outputs: a local folder (:class:`FolderSink`: a temporary file
renamed over the final name) or a prefix on a store (:class:`StoreSink`, ``--out
s3://bucket/relayid/``: one PUT per output, atomic on an object store, see
:func:`relayid._store.write_bytes`).  The catalog is always a local SQLite file.

Inputs may be URLs too (``s3://bucket/prefix/``, any fsspec protocol): the objects under an
input prefix are listed once, with their size and ETag (:func:`relayid.batch.plan.discover`);
each task carries its URL and the worker opens the object (:mod:`relayid._store`).

The batch's ``index.html`` on a store (:func:`write_store_index`) is built in a local temporary
folder from the run's summary rows, the reports read back from the store and a copy of the
catalog (the trends), by :func:`relayid.html.write_batch_html`, then put on the store; the pages
of the reports that the workers did not draw (unchanged inputs) are put beside them, without
figures (the figures need the recording: ``--plots`` draws them in the workers).  The figures
of ``--plots`` that the workers did not draw (unchanged inputs whose figure is not on the store)
are drawn the same way (:func:`write_store_figures`: :func:`relayid.plot.plot_batch` in a
temporary folder, the recording read again from its URL) and put on the store."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .._fs import atomic_write, inside
from .._store import is_url, join, list_objects, read_all, remove, write_bytes

__all__ = [
    "FolderSink",
    "Sink",
    "StoreIndex",
    "StoreSink",
    "sink_for",
    "write_store_figures",
    "write_store_index",
]

#: the largest report read back from a store for the index
MAX_REPORT = 1 << 26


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


@dataclass
class StoreIndex:
    """What :func:`write_store_index` wrote: the index's URL, the pages put beside the reports
    (those the workers had not drawn), and a line per report without a page."""

    index: str
    pages: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


def write_store_index(
    out: str,
    rows: Sequence[Mapping[str, Any]],
    catalog: str,
    config: str | os.PathLike[str] | None = None,
) -> StoreIndex:
    """``index.html`` of a batch whose ``--out`` is the store prefix ``out`` (see the module's
    docstring): ``rows`` the run's summary rows, ``catalog`` its local catalog file.  Every
    object is put whole (one PUT: atomic on an object store); each report read back is bounded
    (:data:`MAX_REPORT`).

    Raises
    ------
    OSError
        The store refused a read or a write (the message names the URL).
    """
    import shutil
    import tempfile

    from ..html import write_batch_html
    from .summary import summary_files

    sink = StoreSink(out)
    tmp = tempfile.mkdtemp(prefix="relayid-index-")
    try:
        for name, data in summary_files(rows).items():
            FolderSink(tmp).write(name, data)
        if os.path.isfile(catalog):
            shutil.copyfile(catalog, os.path.join(tmp, "catalog.sqlite"))
        for r in rows:
            rel = r.get("report")
            if rel and r.get("status") in ("ok", "skipped") and sink.exists(str(rel)):
                FolderSink(tmp).write(str(rel), read_all(sink.where(str(rel)), MAX_REPORT))
        pages = write_batch_html(tmp, config=config, force=True, figures=False)
        result = StoreIndex(sink.where("index.html"), errors=list(pages.errors))
        for p in pages.pages:
            rel = os.path.relpath(p, tmp).replace(os.sep, "/")
            if not sink.exists(rel):
                with open(p, "rb") as f:
                    result.pages.append(sink.write(rel, f.read()))
        with open(pages.index, "rb") as f:
            sink.write("index.html", f.read())
        return result
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_store_figures(
    out: str, rows: Sequence[Mapping[str, Any]], config: str | os.PathLike[str] | None = None
) -> tuple[list[str], list[str]]:
    """The figures (``figures/<report-stem>.png``) of the reports of ``rows`` that are not on
    the store prefix ``out`` yet, drawn in a temporary folder and put there; returns
    ``(written URLs, one line per input that failed)`` as :func:`relayid.plot.plot_batch`."""
    import shutil
    import tempfile

    from ..plot import plot_batch

    sink = StoreSink(out)
    have = {r for r in sink._listing() if r.startswith("figures/")}
    todo, seen = [], set()
    for r in rows:
        rel = r.get("report")
        if not rel or r.get("status") not in ("ok", "skipped") or rel in seen:
            continue
        seen.add(rel)
        stem = os.path.splitext(os.path.basename(str(rel)))[0]
        if f"figures/{stem}.png" not in have and sink.exists(str(rel)):
            todo.append(r)
    if not todo:
        return [], []
    tmp = tempfile.mkdtemp(prefix="relayid-figures-")
    try:
        for r in todo:
            rel = str(r["report"])
            FolderSink(tmp).write(rel, read_all(sink.where(rel), MAX_REPORT))
        drawn, errors = plot_batch(todo, tmp, config, force=True)
        written = []
        for p in drawn:
            with open(p, "rb") as f:
                written.append(sink.write(os.path.relpath(p, tmp).replace(os.sep, "/"), f.read()))
        return written, errors
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
