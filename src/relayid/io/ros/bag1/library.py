"""The ``rosbags.rosbag1`` reader opened on an intact, indexed bag (its container: header,
connections, chunk infos, chunk headers), every read clamped to the bytes left in the file."""

from __future__ import annotations

import os
from typing import Any

from ...._store import is_url


class _Clamped:
    """A binary file of ``size`` bytes whose ``read(n)`` asks for at most the bytes left: a
    length of 4 GiB stated in a small file would otherwise be allocated whole by ``read``
    before the library checks how many bytes it got."""

    def __init__(self, f: Any, size: int) -> None:
        self._f, self._size = f, size

    def read(self, n: int | None = -1) -> bytes:
        if n is None or n < 0:
            return bytes(self._f.read())
        return bytes(self._f.read(min(n, max(0, self._size - self._f.tell()))))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._f, name)


class _ClampedPath:
    """What ``rosbags``' reader opens (``self.path.open('rb')``): the file, reads clamped."""

    def __init__(self, path: Any, size: int) -> None:
        self._path, self._size = path, size

    def open(self, mode: str = "rb") -> _Clamped:
        return _Clamped(self._path.open(mode), self._size)

    def __str__(self) -> str:
        return str(self._path)


def _open_indexed(path: str) -> Any:
    """``rosbags.rosbag1``'s reader opened on ``path`` (header, connections, chunk infos, chunk
    headers), its Index Data records read by the library but kept as the file span after
    their chunk (``spans[chunk_pos] = (start, end)``); None when the library refuses the bag
    (not indexed, cut short, damaged index, no chunks ...) or a chunk's stated size runs
    past the file's end.  Every read of the library asks for at most the bytes left
    in the file (:class:`_Clamped`), so no stated length is allocated before it is checked."""
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import Header, RecordType, read_bytes, read_uint32

    if is_url(path):  # (the library opens a local path; the bytes in memory are walked by hand)
        return None
    size = os.stat(path).st_size

    class _Index(Reader):
        spans: dict[int, tuple[int, int]]

        def open(self) -> None:
            real = self.path
            self.path = _ClampedPath(real, size)  # type: ignore[assignment]
            try:
                super().open()
            finally:
                self.path = real

        def read_index_data(self, pos: int, indexes: Any) -> None:
            """One Index Data record, parsed and checked by the library (its header, its
            data's length); its file span kept instead of one tuple per message."""
            assert self.bio is not None
            start = self.bio.tell()
            Header.read(self.bio, RecordType.IDXDATA)
            read_bytes(self.bio, read_uint32(self.bio))
            a, _b = self.spans.get(pos, (start, start))
            self.spans[pos] = (a, self.bio.tell())

    try:
        r = _Index(path)
        r.spans = {}
        r.open()
    except Exception:  # noqa: BLE001 - rosbags' ReaderError, and its parsers' errors
        return None
    if (
        not r.chunk_infos
        or r.bio is None
        or any(c.datapos + c.datasize > size for c in r.chunks.values())
    ):
        r.close()
        return None
    return r


def _decompressors() -> dict[str, Any]:
    from rosbags.rosbag1.reader import decompressors

    return dict(decompressors)
