"""The batch's rerun logic (``batch/plan.py``: ``input_size``, ``pair_loops``, ``input_stats``,
``unchanged``) against what the catalog holds and the bytes on disk.

Each decision is checked against its truth: sizes against the bytes written, SHA-256 against
``hashlib`` of the bytes, the skip against the catalog row a real :class:`Catalog` recorded and
read back (``previous()``), one condition changed at a time.  Fast (no analysis): these are the
targeted tests of ``python scripts/mutation.py rerun``.
"""

from __future__ import annotations

import hashlib
import os

import pytest

from relayid._store import ObjectInfo
from relayid.batch.plan import Found, input_size, input_stats, pair_loops, unchanged
from relayid.batch.summary import summary_row
from relayid.catalog import Catalog
from relayid.config import BatchConfig, LoopSpec

VERSION = "9.9.9"
SUMMARY = {"format": "csv", "Ku": 1.5, "per_test": [{"test": 0, "Ku": 1.5}, {"test": 1}]}


def _found(path) -> Found:  # type: ignore[no-untyped-def]
    p = os.path.abspath(path)
    return Found(p, os.path.basename(p), os.path.basename(p))


def _write(path, data: bytes) -> Found:  # type: ignore[no-untyped-def]
    with open(path, "wb") as f:
        f.write(data)
    return _found(path)


def _recorded(tmp_path, rows):  # type: ignore[no-untyped-def]
    """The catalog's ``previous()`` after recording ``rows`` (dicts of record()'s fields)."""
    with Catalog(tmp_path / "catalog.sqlite") as cat:
        run = cat.start_run(tool_version=VERSION)
        for r in rows:
            fields = {
                "display": os.path.basename(r["input"]),
                "error": None,
                "tool_version": VERSION,
                "run_id": run,
                "duration_s": 0.1,
                "summary": SUMMARY,
                "recorded_at": None,
                "status": "ok",
                "size": None,
                "mtime_ns": None,
                "sha256": None,
                "config_hash": "h",
                "report": None,
                **r,
            }
            cat.record(**fields)
        return cat.previous()


# -------------------------------------------------------------------------- input_size


def test_input_size_of_a_file_is_its_stat_size_and_of_a_folder_the_sum_of_all_its_files(
    tmp_path,
):
    f = tmp_path / "a.csv"
    f.write_bytes(b"x" * 37)
    assert input_size(str(f), os.stat(f)) == 37
    # the stat given is what counts for a file (not read again)
    other = tmp_path / "b.csv"
    other.write_bytes(b"y" * 5)
    assert input_size(str(f), os.stat(other)) == 5
    bag = tmp_path / "bag"
    (bag / "sub" / "deeper").mkdir(parents=True)
    (bag / "metadata.yaml").write_bytes(b"m" * 11)
    (bag / "bag_0.db3").write_bytes(b"d" * 1000)
    (bag / "sub" / "x").write_bytes(b"s" * 7)
    (bag / "sub" / "deeper" / "y").write_bytes(b"t" * 3)
    assert input_size(str(bag), os.stat(bag)) == 11 + 1000 + 7 + 3
    (tmp_path / "empty").mkdir()
    assert input_size(str(tmp_path / "empty"), os.stat(tmp_path / "empty")) == 0


# -------------------------------------------------------------------------- pair_loops


def test_pair_loops_pairs_each_recording_with_each_loop_it_matches_and_counts_the_rest():
    a, b = LoopSpec("a", ("plant/*",)), LoopSpec("b", ("*/x.csv",))
    again = LoopSpec("a", ("*",))  # a second table of loop a: the first of each name wins
    cfg = BatchConfig((a, b, again))
    found = [
        Found("/d/plant/x.csv", "plant/x.csv", "plant/x.csv"),
        Found("/d/other/y.csv", "other/y.csv", "other/y.csv"),
        Found("/d/plant/y.csv", "plant/y.csv", "plant/y.csv"),
        Found("/d/zz/x.csv", "zz/x.csv", "zz/x.csv"),
    ]
    pairs, ignored = pair_loops(found, cfg)
    assert [(f.relpath, s.name) for f, s in pairs] == [
        ("plant/x.csv", "a"),
        ("plant/x.csv", "b"),
        ("other/y.csv", "a"),  # matched by the second table of a only
        ("plant/y.csv", "a"),
        ("zz/x.csv", "b"),  # in the config's order of tables
        ("zz/x.csv", "a"),
    ]
    assert pairs[2][1] is again and pairs[0][1] is a
    assert ignored == 0
    cfg2 = BatchConfig((LoopSpec("only", ("plant/*",)),))
    pairs2, ignored2 = pair_loops(found, cfg2)
    assert [f.relpath for f, _ in pairs2] == ["plant/x.csv", "plant/y.csv"]
    assert ignored2 == 2
    assert pair_loops([], cfg2) == ([], 0)


# -------------------------------------------------------------------------- input_stats


def _pairs(found, *names):  # type: ignore[no-untyped-def]
    return [(f, LoopSpec(n)) for f in found for n in names]


def test_an_input_the_catalog_never_saw_is_stat_ed_not_hashed(tmp_path):
    f = _write(tmp_path / "new.csv", b"t,u,y\n" * 10)
    st = os.stat(f.key)
    stats, hashed = input_stats(_pairs([f], "a", "b"), {}, False)
    assert stats == {f.key: (60, st.st_mtime_ns, None)}  # the worker hashes what it reads
    assert hashed == 0


def test_an_input_of_the_catalog_s_size_and_mtime_keeps_the_catalog_s_sha256(tmp_path):
    data = b"0,1,2\n" * 50
    f = _write(tmp_path / "same.csv", data)
    st = os.stat(f.key)
    sha = hashlib.sha256(data).hexdigest()
    prev = _recorded(
        tmp_path,
        [
            dict(input=f.key, loop="a", size=st.st_size, mtime_ns=st.st_mtime_ns)
            | dict(sha256=sha, config_hash="h", report="r.json")
        ],
    )
    # rewritten with other bytes of the same size and its old mtime: not read (like rsync)
    _write(tmp_path / "same.csv", b"9,9,9\n" * 50)
    os.utime(f.key, ns=(st.st_atime_ns, st.st_mtime_ns))
    stats, hashed = input_stats(_pairs([f], "a"), prev, False)
    assert stats == {f.key: (300, st.st_mtime_ns, sha)}
    assert hashed == 0
    # force: the worker hashes it, whatever the catalog says
    stats, hashed = input_stats(_pairs([f], "a"), prev, True)
    assert stats == {f.key: (300, st.st_mtime_ns, None)}
    assert hashed == 0


@pytest.mark.parametrize("change", ["size", "mtime"])
def test_an_input_whose_size_or_mtime_moved_is_hashed_here_once(tmp_path, change):
    f = _write(tmp_path / "moved.csv", b"a" * 100)
    st = os.stat(f.key)
    prev = _recorded(
        tmp_path,
        [
            dict(input=f.key, loop=n, size=100, mtime_ns=st.st_mtime_ns, sha256="0" * 64)
            | dict(config_hash="h", report=f"{n}.json")
            for n in ("a", "b")
        ],
    )
    new = b"b" * (101 if change == "size" else 100)
    _write(tmp_path / "moved.csv", new)
    mtime = st.st_mtime_ns + (0 if change == "size" else 1_000_000_000)
    os.utime(f.key, ns=(mtime, mtime))
    # two loops of the same input: one hash
    stats, hashed = input_stats(_pairs([f], "a", "b"), prev, False)
    assert stats == {f.key: (len(new), mtime, hashlib.sha256(new).hexdigest())}
    assert hashed == 1


@pytest.mark.parametrize("missing", ["sha256", "size", "mtime_ns"])
def test_a_catalog_row_without_size_mtime_or_hash_is_not_known(tmp_path, missing):
    """A row with a field unknown (an older catalog, a failed read) cannot vouch for the
    content: the input is the worker's to hash."""
    f = _write(tmp_path / "x.csv", b"c" * 10)
    st = os.stat(f.key)
    row = dict(input=f.key, loop="a", size=10, mtime_ns=st.st_mtime_ns, sha256="1" * 64)
    row[missing] = None
    prev = _recorded(tmp_path, [row | dict(config_hash="h", report="r")])
    stats, hashed = input_stats(_pairs([f], "a"), prev, False)
    assert stats == {f.key: (10, st.st_mtime_ns, None)}
    assert hashed == 0


def test_a_folder_input_s_size_is_its_files_and_an_object_s_version_its_etag(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_bytes(b"m" * 4)
    (bag / "bag_0.db3").write_bytes(b"d" * 20)
    fb = _found(bag)
    obj = Found("s3://b/k.csv", "k.csv", "k.csv", ObjectInfo("s3://b/k.csv", 1234, '"abc"'))
    noetag = Found("s3://b/n.csv", "n.csv", "n.csv", ObjectInfo("s3://b/n.csv", 8, None))
    stats, hashed = input_stats(_pairs([fb, obj, noetag], "a"), {}, False)
    assert stats == {
        fb.key: (24, os.stat(bag).st_mtime_ns, None),
        obj.key: (1234, None, 'etag:"abc":1234'),
        noetag.key: (8, None, None),
    }
    assert hashed == 0
    # an object is never hashed, even where the catalog knows it with another version
    prev = _recorded(
        tmp_path,
        [dict(input=obj.key, loop="a", size=1234, mtime_ns=5, sha256="etag:old:1234")]
        + [dict(input=fb.key, loop="a", size=24, mtime_ns=1, sha256="2" * 64)],
    )
    stats, hashed = input_stats(_pairs([obj, fb], "a"), prev | {}, False)
    assert stats[obj.key] == (1234, None, 'etag:"abc":1234')
    assert hashed == 1  # the folder (mtime moved) only


def test_an_input_that_is_gone_or_not_a_regular_file_gets_no_numbers(tmp_path):
    gone = _found(tmp_path / "gone.csv")
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    ff = _found(fifo)
    ok = _write(tmp_path / "ok.csv", b"z" * 3)
    stats, hashed = input_stats(_pairs([gone, ff, ok], "a"), {}, False)
    assert stats[gone.key] == (None, None, None)
    assert stats[ff.key] == (None, None, None)
    assert stats[ok.key] == (3, os.stat(ok.key).st_mtime_ns, None)
    assert hashed == 0


# -------------------------------------------------------------------------- unchanged


def _skip_case(tmp_path):  # type: ignore[no-untyped-def]
    """An input recorded ``ok`` by the catalog, its report in place: (pairs, names, stats,
    previous, out)."""
    data = b"1,2,3\n" * 20
    f = _write(tmp_path / "in.csv", data)
    sha = hashlib.sha256(data).hexdigest()
    spec = LoopSpec("a", ("*",), {"u": "op"})
    out = tmp_path / "out"
    (out / "reports").mkdir(parents=True)
    (out / "reports" / "in.json").write_text("{}")
    prev = _recorded(
        tmp_path,
        [
            dict(input=f.key, loop="a", size=len(data), mtime_ns=1, sha256=sha)
            | dict(config_hash=spec.config_hash, report="reports/in.json")
        ],
    )
    stats = {f.key: (len(data), 1, sha)}
    return [(f, spec)], ["reports/in.json"], stats, prev, str(out)


def test_an_unchanged_ok_input_is_skipped_with_the_catalog_s_summary(tmp_path):
    pairs, names, stats, prev, out = _skip_case(tmp_path)
    rows, todo = unchanged(pairs, names, stats, prev, False, out, VERSION)
    f, spec = pairs[0]
    sha = stats[f.key][2]
    assert todo == []
    assert rows == [summary_row(f, spec, "skipped", None, SUMMARY, names[0], sha)]
    # one row per relay test, the catalog's values in them
    assert [(r["status"], r["test"], r.get("Ku")) for r in rows[0]] == [
        ("skipped", 0, 1.5),
        ("skipped", 1, 1.5),
    ]
    assert {r["sha256"] for r in rows[0]} == {sha}
    assert {r["report"] for r in rows[0]} == {"reports/in.json"}


@pytest.mark.parametrize(
    "what",
    [
        "force",
        "not in the catalog",
        "failed last time",
        "no hash",
        "other hash",
        "other config",
        "other version",
        "other report name",
        "report gone",
        "report a folder",
    ],
)
def test_an_input_with_one_thing_changed_is_done_again(tmp_path, what):
    pairs, names, stats, prev, out = _skip_case(tmp_path)
    f, spec = pairs[0]
    force, version = False, VERSION
    if what == "force":
        force = True
    elif what == "not in the catalog":
        prev = {}
    elif what == "failed last time":
        row = dict(input=f.key, loop="a", size=120, mtime_ns=1, sha256=stats[f.key][2])
        row |= dict(config_hash=spec.config_hash, report=names[0], status="failed")
        prev = _recorded(tmp_path, [row])
    elif what == "no hash":
        stats = {f.key: (stats[f.key][0], 1, None)}
    elif what == "other hash":
        stats = {f.key: (stats[f.key][0], 1, "f" * 64)}
    elif what == "other config":
        pairs = [(f, LoopSpec("a", ("*",), {"u": "other"}))]
    elif what == "other version":
        version = "9.9.10"
    elif what == "other report name":
        names = ["reports/in-2.json"]
        os.makedirs(os.path.join(out, "reports"), exist_ok=True)
        open(os.path.join(out, names[0]), "w").close()
    elif what == "report gone":
        os.remove(os.path.join(out, names[0]))
    elif what == "report a folder":
        os.remove(os.path.join(out, names[0]))
        os.mkdir(os.path.join(out, names[0]))
    rows, todo = unchanged(pairs, names, stats, prev, force, out, version)
    assert rows == [None]
    assert todo == [0]


def test_unchanged_asks_exists_about_the_report_name_and_mixes_skips_and_todos(tmp_path):
    pairs, names, stats, prev, out = _skip_case(tmp_path)
    f, spec = pairs[0]
    g = _write(tmp_path / "new.csv", b"n")
    pairs = [(g, spec), (f, spec), (f, LoopSpec("b"))]
    names = ["reports/new.json", names[0], "reports/in-b.json"]
    stats = stats | {g.key: (1, 1, "3" * 64)}
    asked: list[str] = []

    def exists(rel: str) -> bool:
        asked.append(rel)
        return True

    rows, todo = unchanged(pairs, names, stats, prev, False, "/nowhere", VERSION, exists)
    assert todo == [0, 2]
    assert rows[0] is None and rows[2] is None
    assert rows[1] is not None and rows[1][0]["status"] == "skipped"
    assert asked == ["reports/in.json"]  # only for a pair otherwise unchanged
    # the report given as gone: done again, whatever is under out
    rows, todo = unchanged(pairs, names, stats, prev, False, out, VERSION, lambda rel: False)
    assert todo == [0, 1, 2] and rows == [None, None, None]


def test_several_changed_inputs_of_several_loops_are_each_hashed_once(tmp_path):
    old = [_write(tmp_path / f"{n}.csv", b"o" * 10) for n in ("p", "q", "r")]
    prev = _recorded(
        tmp_path,
        [
            dict(input=f.key, loop=loop, size=10, mtime_ns=1, sha256="4" * 64)
            for f in old
            for loop in ("a", "b")
        ],
    )
    data = {f.key: f.key.encode() * 3 for f in old}
    for f in old:
        _write(f.key, data[f.key])
    new = _write(tmp_path / "s.csv", b"new")
    # each input with two loops, one after the other, then an input the catalog never saw
    stats, hashed = input_stats(_pairs(old + [new], "a", "b"), prev, False)
    assert stats == {
        **{
            f.key: (
                len(data[f.key]),
                os.stat(f.key).st_mtime_ns,
                hashlib.sha256(data[f.key]).hexdigest(),
            )
            for f in old
        },
        new.key: (3, os.stat(new.key).st_mtime_ns, None),
    }
    assert hashed == 3
