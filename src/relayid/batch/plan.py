"""What a batch will do, decided before any work: the recordings under the inputs (files,
folders searched recursively, globs), each paired with its loops, the report name of each
pair, and which pairs are unchanged since the last run (skipped).  No analysis, no writing."""

from __future__ import annotations

import glob as _glob
import hashlib
import os
import re
import stat
from collections import defaultdict
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .._store import ObjectInfo, is_url
from ..catalog import CATALOG_NAME, PreviousResult
from ..config import BatchConfig, LoopSpec
from ..errors import BatchError, RelayIdError

#: File suffixes that are recordings (even when their content is unreadable: then the input is a
#: ``failed`` row).  Other files count only when their content is a binary recording format.
RECORDING_SUFFIXES = frozenset({".csv", ".tsv", ".txt", ".parquet", ".pq", ".mcap", ".bag"})


#: the lock file a running batch holds in ``--out``
LOCK_NAME = ".relayid-batch.lock"
#: what a batch writes at the top of ``--out`` (files, then folders)
OUT_FILES = (
    CATALOG_NAME,
    CATALOG_NAME + "-wal",
    CATALOG_NAME + "-shm",
    CATALOG_NAME + "-journal",
    LOCK_NAME,
    "summary.csv",
    "summary.parquet",
    "index.html",
)
OUT_FOLDERS = ("reports", "figures")


# ---------------------------------------------------------------------------- discovery


@dataclass(frozen=True)
class Found:
    """A recording found under an input: ``key`` (absolute path) identifies it in the catalog,
    ``display`` is the path as found, ``relpath`` (``/``-separated) is what ``match`` sees."""

    key: str
    display: str
    relpath: str
    #: an object on a store: its size and version from the listing (no request per object)
    obj: ObjectInfo | None = field(default=None, compare=False)


def _is_bag_dir(p: str) -> bool:
    return os.path.isfile(os.path.join(p, "metadata.yaml"))


def _is_recording(p: str) -> bool:
    if not os.path.isfile(p):  # a FIFO or a device found in a folder is no recording
        return False
    if os.path.splitext(p)[1].lower() in RECORDING_SUFFIXES:
        return True
    from ..io import detect_format

    try:
        return detect_format(p) != "csv"  # the CSV sniffer accepts any text: not enough
    except RelayIdError:
        return False


def _is_output(path: str, skip: set[str]) -> bool:
    """A file a batch wrote at the top of an output folder in ``skip``."""
    parent = os.path.realpath(os.path.dirname(os.path.abspath(path)))
    return parent in skip and os.path.basename(path) in OUT_FILES


#: spreadsheet suffixes: a file so named is counted by its suffix among the files not analysed
SPREADSHEET_SUFFIXES = frozenset({".xlsx", ".xls", ".xlsm", ".xlsb", ".ods"})


def skip_reason(path: str) -> str:
    """Why a file found in a folder or by a glob is not analysed: its suffix for a spreadsheet
    (``.xlsx``), else ``not a recording``."""
    ext = os.path.splitext(path)[1].lower()
    return ext if ext in SPREADSHEET_SUFFIXES else "not a recording"


def _walk(top: str, skip: set[str], passed: dict[str, int] | None = None) -> Iterator[str]:
    """Recordings under folder ``top`` (sorted; hidden entries, ``skip`` and the insides of ROS 2
    bag folders are not searched); ``passed``: counts the other files by :func:`skip_reason`."""
    yield from sorted(_walk_unsorted(top, skip, passed))


def _walk_unsorted(top: str, skip: set[str], passed: dict[str, int] | None = None) -> Iterator[str]:
    for dirpath, dirnames, filenames in os.walk(top):
        keep = []
        own = os.path.realpath(dirpath) in skip  # --out is the input folder: not its outputs
        for d in sorted(dirnames):
            full = os.path.join(dirpath, d)
            if d.startswith(".") or os.path.realpath(full) in skip or (own and d in OUT_FOLDERS):
                continue
            if _is_bag_dir(full):
                yield full
            else:
                keep.append(d)
        dirnames[:] = keep
        for f in sorted(filenames):
            full = os.path.join(dirpath, f)
            if f.startswith(".") or (own and f in OUT_FILES):
                continue
            if _is_recording(full):
                yield full
            elif passed is not None:
                why = skip_reason(full)
                passed[why] = passed.get(why, 0) + 1


def _glob_root(pattern: str) -> str:
    parts = pattern.replace(os.sep, "/").split("/")
    static = []
    for part in parts:
        if _glob.has_magic(part):
            break
        static.append(part)
    root = "/".join(static)
    return root if root else "."


def _rel(path: str, root: str) -> str:
    return os.path.relpath(path, root).replace(os.sep, "/")


def discover(
    inputs: Sequence[str | os.PathLike[str]],
    *,
    exclude: Sequence[str] = (),
    passed: dict[str, int] | None = None,
) -> tuple[list[Found], list[str]]:
    """The recordings named by ``inputs``, in order, without duplicates; and warnings.

    A file is taken as it is (an unreadable one becomes a ``failed`` row); a folder holding
    ``metadata.yaml`` is a ROS 2 bag; any other folder is searched recursively for files with a
    recording suffix (:data:`RECORDING_SUFFIXES`) or a binary recording format; a glob
    (``*``, ``?``, ``[...]``, ``**``) is expanded, each match taken as above.  Folders in
    ``exclude`` (the output folder) are not searched.  ``passed``: a dict that counts the files
    found in folders or by globs that are not recordings, by :func:`skip_reason` (hidden files
    and the batch's own outputs are not counted).

    Raises
    ------
    BatchError
        An input that is not a glob does not exist.
    """
    skip = {os.path.realpath(e) for e in exclude}
    found: list[Found] = []
    seen: set[str] = set()
    notes: list[str] = []

    def add(path: str, root: str, relpath: str | None = None) -> None:
        key = os.path.abspath(path)
        if key not in seen:
            seen.add(key)
            found.append(Found(key, path, relpath or _rel(path, root)))

    def take(path: str, root: str | None) -> None:
        if os.path.isdir(path) and not _is_bag_dir(path):
            for p in _walk(path, skip, passed):
                add(p, root or path)
        else:
            base = os.path.dirname(os.path.abspath(path)) if root is None else root
            add(path, base)

    for item in inputs:
        s = os.fspath(item)
        if is_url(s):
            for f in _url_input(s, exclude, passed, notes):
                if f.key not in seen:
                    seen.add(f.key)
                    found.append(f)
            continue
        if _glob.has_magic(s) and not os.path.exists(s):
            matches = sorted(_glob.glob(s, recursive=True))
            if not matches:
                notes.append(f"{s}: the pattern matches nothing")
            root = _glob_root(s)
            for m in _glob_takes(matches, skip, passed):
                take(m, root)
            continue
        if not os.path.exists(s):
            raise BatchError(f"{s}: no such file or directory")
        take(s, None)
    return found, notes


def _url_input(
    url: str, exclude: Sequence[str], passed: dict[str, int] | None, notes: list[str]
) -> list[Found]:
    """The recordings of a URL input: a glob (``*``, ``?``, ``[...]``, ``**`` after the
    bucket, through fsspec's glob: one listing) or :func:`_objects`.  A glob that matches
    nothing is a note (as a local one), unless an object has that very name."""
    if not _glob.has_magic(url.split("://", 1)[1]):
        return _objects(url, exclude, passed)
    from .._store import glob_objects

    try:
        matches = glob_objects(url)
    except RelayIdError as err:
        raise BatchError(str(err)) from None
    if not matches:
        try:
            return _objects(url, exclude, passed)
        except BatchError:
            notes.append(f"{url}: the pattern matches nothing")
            return []
    root = _glob_root(url.split("://", 1)[1])
    base = url.split("://", 1)[0] + "://" + root.rstrip("/") + "/"
    skip = tuple(e.rstrip("/") + "/" for e in exclude if is_url(e))
    out: list[Found] = []
    for o in matches:
        if o.url.startswith(skip):
            continue
        if o.directory:  # a prefix matched: every recording under it
            out += _objects(o.url.rstrip("/") + "/", exclude, passed)
            continue
        rel = o.url[len(base) :] if o.url.startswith(base) else o.url.rsplit("/", 1)[-1]
        if os.path.splitext(rel)[1].lower() in RECORDING_SUFFIXES:
            out.append(Found(o.url, o.url, rel, o))
        elif passed is not None:
            why = skip_reason(rel)
            passed[why] = passed.get(why, 0) + 1
    return out


def _objects(url: str, exclude: Sequence[str], passed: dict[str, int] | None) -> list[Found]:
    """The recordings at a URL: the object itself, or every object under the prefix with a
    recording suffix (:data:`RECORDING_SUFFIXES`; the others counted in ``passed``), from one
    listing that gives each object's size and ETag.  The output prefix is not searched.

    Raises
    ------
    BatchError
        Nothing at the URL, or the store cannot be reached (one line naming the URL).
    """
    from .._store import list_objects, object_info

    try:
        info = object_info(url)
    except RelayIdError as err:
        raise BatchError(str(err)) from None
    if not info.directory and not url.endswith("/"):
        return [Found(url, url, url.rsplit("/", 1)[-1], info)]
    skip = tuple(e.rstrip("/") + "/" for e in exclude if is_url(e))
    base = url.rstrip("/") + "/"
    out = []
    try:
        objects = list(list_objects(url))
    except RelayIdError as err:
        raise BatchError(str(err)) from None
    for o in objects:
        if o.url.startswith(skip):
            continue
        rel = o.url[len(base) :] if o.url.startswith(base) else o.url.rsplit("/", 1)[-1]
        if os.path.splitext(rel)[1].lower() in RECORDING_SUFFIXES:
            out.append(Found(o.url, o.url, rel, o))
        elif passed is not None:
            why = skip_reason(rel)
            passed[why] = passed.get(why, 0) + 1
    return out


def _glob_takes(matches: Sequence[str], skip: set[str], passed: dict[str, int] | None) -> list[str]:
    """The matches of a glob that :func:`discover` takes: folders (not ``skip``) and
    recordings (not hidden, not a batch's output); ``passed`` counts the other files."""
    out = []
    for m in matches:
        if os.path.isdir(m):
            if os.path.realpath(m) not in skip:
                out.append(m)
        elif not os.path.basename(m).startswith(".") and not _is_output(m, skip):
            if _is_recording(m):
                out.append(m)
            elif passed is not None:
                why = skip_reason(m)
                passed[why] = passed.get(why, 0) + 1
    return out


# ---------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class Task:
    """One input x loop: what a worker needs (picklable, plain data)."""

    path: str  # absolute
    loop: LoopSpec
    #: what the worker also draws from the recording it read: "png" (the figures of
    #: ``--plots``), "page" (the post-mortem page of ``--html``)
    outputs: tuple[str, ...] = ()


# ---------------------------------------------------------------------------- names


def _safe(s: str, limit: int = 100) -> str:
    out = re.sub(r"[^A-Za-z0-9._-]+", "_", s).strip("._-") or "_"
    if len(out) > limit:
        out = out[: limit - 9] + "-" + hashlib.sha256(s.encode()).hexdigest()[:8]
    return out


def _stem_and_ext(relpath: str) -> tuple[str, str]:
    """The stem and the suffix of an input; a stem that would end the report's name in
    ``.json.json`` (``x.json.mcap``) keeps the suffix: ``x.json.mcap``, no suffix."""
    base, ext = os.path.splitext(relpath.rstrip("/"))
    if base.lower().endswith(".json") and ext:
        return base + ext, ""
    return base, ext


def allocate_names(
    tasks: Sequence[tuple[Found, LoopSpec]], previous: Mapping[tuple[str, str], PreviousResult]
) -> list[str]:
    """``reports/<loop>__<stem>.json`` for each task, relative to DIR: the name it had in the
    catalog, else the safe stem; where stems collide (``a.csv`` and ``a.parquet``), the suffix
    is kept (``<loop>__a.csv.json``), and a hash of the path if that still collides.

    A collision is among all the tasks, those named in the catalog included: after a batch
    killed mid-way, the rerun names its remaining tasks as the uninterrupted batch would have
    (``a.parquet`` stays ``<loop>__a.parquet.json`` though ``a.csv`` alone is left to do)."""
    names: list[str | None] = [None] * len(tasks)
    mine = {(f.key, s.name) for f, s in tasks}
    taken = {p.report for k, p in previous.items() if p.report and k not in mine}
    for i, (f, s) in enumerate(tasks):
        prev = previous.get((f.key, s.name))
        if prev is not None and prev.report:
            names[i] = prev.report
            taken.add(prev.report)
    groups: dict[str, list[int]] = defaultdict(list)
    for i, (f, s) in enumerate(tasks):
        stem, _ext = _stem_and_ext(f.relpath)
        groups[f"reports/{_safe(s.name)}__{_safe(stem)}.json"].append(i)
    for base, members in groups.items():
        idx = [i for i in members if names[i] is None]
        if len(members) == 1 and idx and base not in taken:
            names[idx[0]] = base
            taken.add(base)
            continue
        for i in idx:
            f, s = tasks[i]
            stem, ext = _stem_and_ext(f.relpath)
            cand = f"reports/{_safe(s.name)}__{_safe(stem + ext)}.json"
            if cand in taken:  # (loops TIC_101 and TIC/101 share a safe name: the hash
                # is of the input and the loop's own name)
                h = hashlib.sha256(f"{f.key}\0{s.name}".encode()).hexdigest()[:8]
                cand = f"reports/{_safe(s.name)}__{_safe(stem + ext)}-{h}.json"
            names[i] = cand
            taken.add(cand)
    return [n for n in names if n is not None]


def input_size(path: str, st: os.stat_result) -> int:
    if os.path.isdir(path):
        return sum(
            os.path.getsize(os.path.join(r, f)) for r, _d, files in os.walk(path) for f in files
        )
    return st.st_size


# ---------------------------------------------------------------------------- what to do

#: per input: (size [bytes], mtime [ns], SHA-256) -- None where unknown
Stats = dict[str, tuple[int | None, int | None, str | None]]


def pair_loops(
    found: Sequence[Found], cfg: BatchConfig
) -> tuple[list[tuple[Found, LoopSpec]], int]:
    """Each recording with each loop of the config it belongs to, and the number of
    recordings that belong to none."""
    pairs: list[tuple[Found, LoopSpec]] = []
    ignored = 0
    for f in found:
        specs = cfg.loops_for(f.relpath)
        if not specs:
            ignored += 1
        pairs.extend((f, s) for s in specs)
    return pairs, ignored


def input_stats(
    pairs: Sequence[tuple[Found, LoopSpec]],
    previous: Mapping[tuple[str, str], PreviousResult],
    force: bool,
) -> tuple[Stats, int]:
    """Size, modification time and SHA-256 of every input, and how many were hashed here.

    An input whose size and modification time are those of the last run keeps its SHA-256
    (as git's index and rsync do): a scheduled rerun over large exports reads only what
    changed.  An input the catalog has never seen (and every input under ``force``) is
    analysed whatever its hash, so it is not read here: the worker's report carries the
    SHA-256 of the bytes it analysed.  An input that cannot be stat'ed gets no numbers (the
    worker reports why)."""
    from ..io import file_sha256

    known: Stats = {}
    for p in previous.values():
        if p.sha256 is not None and p.size is not None and p.mtime_ns is not None:
            known[p.input] = (p.size, p.mtime_ns, p.sha256)
    stats: Stats = {}
    hashed = 0
    for f, _s in pairs:
        if f.key in stats:
            continue
        if f.obj is not None:  # an object: its version is its ETag, never a re-hash
            stats[f.key] = (f.obj.size, None, object_version(f.obj))
            continue
        try:
            st = os.stat(f.key)
            if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                raise OSError("not a regular file")  # a FIFO would block the hash
            size, mtime = input_size(f.key, st), st.st_mtime_ns
            old = known.get(f.key)
            if not force and old is not None and old[:2] == (size, mtime):
                stats[f.key] = old
            elif force or old is None:
                stats[f.key] = (size, mtime, None)  # the worker's hash
            else:
                stats[f.key] = (size, mtime, file_sha256(f.key))
                hashed += 1
        except OSError:
            stats[f.key] = (None, None, None)
    return stats, hashed


def object_version(obj: ObjectInfo) -> str | None:
    """What the catalog's ``sha256`` column holds for an object on a store: ``etag:<ETag>``
    with its size (the object is not hashed: that would read all of it)."""
    return None if obj.etag is None else f"etag:{obj.etag}:{obj.size}"


def unchanged(
    pairs: Sequence[tuple[Found, LoopSpec]],
    names: Sequence[str],
    stats: Stats,
    previous: Mapping[tuple[str, str], PreviousResult],
    force: bool,
    out: str,
    version: str,
    exists: Any = None,
) -> tuple[list[list[dict[str, Any]] | None], list[int]]:
    """The summary rows of the pairs that are skipped (same content, loop config and relayid
    version as their last ``ok`` run, whose report is still there), None for the others, and
    the indices of the others (to do).  ``exists(rel)``: whether the report ``rel`` is
    still there (default: a file under ``out``)."""
    from ..report.rows import report_rows

    if exists is None:

        def exists(rel: str) -> bool:
            return os.path.isfile(os.path.join(out, rel))

    rows: list[list[dict[str, Any]] | None] = [None] * len(pairs)
    todo: list[int] = []
    for i, (f, s) in enumerate(pairs):
        prev = previous.get((f.key, s.name))
        sha = stats[f.key][2]
        if (
            not force
            and prev is not None
            and prev.status == "ok"
            and sha is not None
            and prev.sha256 == sha
            and prev.config_hash == s.config_hash
            and prev.tool_version == version
            and prev.report == names[i]
            and exists(names[i])
        ):
            rows[i] = report_rows(f.display, s.name, "skipped", None, prev.summary, names[i], sha)
        else:
            todo.append(i)
    return rows, todo
