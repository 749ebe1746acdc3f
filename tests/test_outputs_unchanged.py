"""Issue 37: splitting the output modules (``html``, ``plot``, ``report/__init__``, ``cli``)
into packages moved code only.  ``scripts/render_outputs.py`` renders what they make of the
committed sample reports (each report written again, its terminal summary, ``relayid tune``,
the page with and without the figure, the figure as SVG, PNG and PDF, a batch's index and
pages with their figures, the CLI's help) once with the tree before the split (:data:`BASE`,
from git) and once with this tree: the two folders must hold the same files, byte for byte.

When a later change moves a page or a figure on purpose, this test fails: compare with the
commit before that change instead (set :data:`BASE` to it)."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest
from helpers import REPO

#: the last commit before the split (issue 37)
BASE = "cbb9e3117e1e3c59ac750c0a434c431edb4bfda2"
SCRIPT = REPO / "scripts" / "render_outputs.py"
#: the reports drawn (figures take ~1 s each): the Wood-Berry FOPDT and the SOPDT at 50 ms
FIGURES = ("ex1_wood_berry.csv", "ex4_sopdt_50ms.mcap")
BATCH_INPUTS = ("sample_logs/ex3_fopdt.csv", "sample_logs/ex4_sopdt_50ms.mcap")


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by its relative path (the batch's SQLite catalog left out:
    reading it writes its journal)."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.name.startswith("catalog.sqlite")
    }


def _differences(a: Path, b: Path) -> list[str]:
    """One line per file that is in one folder only or differs (with its first differing line)."""
    fa, fb = _files(a), _files(b)
    out = [f"{k}: only in {a.name}" for k in sorted(fa.keys() - fb.keys())]
    out += [f"{k}: only in {b.name}" for k in sorted(fb.keys() - fa.keys())]
    for k in sorted(fa.keys() & fb.keys()):
        if fa[k] != fb[k]:
            la, lb = fa[k].splitlines(), fb[k].splitlines()
            pairs = enumerate(zip(la, lb, strict=False))
            i = next((i for i, (x, y) in pairs if x != y), min(len(la), len(lb)))
            got = (la[i] if i < len(la) else b"")[:120], (lb[i] if i < len(lb) else b"")[:120]
            out.append(f"{k}: differs at line {i + 1}: {got[0]!r} != {got[1]!r}")
    return out


def _base_tree(dst: Path) -> Path:
    """``src/relayid`` at :data:`BASE`, extracted into ``dst`` (skip where git or the commit is
    not there, e.g. an unpacked sdist or a shallow clone)."""
    git = shutil.which("git")
    if git is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    have = subprocess.run(
        [git, "-C", str(REPO), "cat-file", "-e", f"{BASE}^{{commit}}"], capture_output=True
    )
    if have.returncode != 0:
        pytest.skip(f"the commit {BASE[:9]} is not in this clone")
    tar = subprocess.run(
        [git, "-C", str(REPO), "archive", "--format=tar", BASE, "src/relayid"],
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(dst, **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    return dst / "src"


def _render(src: Path, out: Path, batch: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(src), "SOURCE_DATE_EPOCH": "0", "MPLBACKEND": "Agg"}
    r = subprocess.run(
        [sys.executable, str(SCRIPT), str(out), "--figures", *FIGURES, "--batch", str(batch)],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
    )
    assert r.returncode == 0, r.stderr[-3000:]


def test_the_split_output_modules_render_the_sample_reports_as_before(tmp_path):
    pytest.importorskip("matplotlib")
    base_src = _base_tree(tmp_path / "base")
    batch = tmp_path / "batch"
    r = subprocess.run(
        [sys.executable, "-m", "relayid", "batch", *BATCH_INPUTS, "--out", str(batch)]
        + ["--config", "sample_logs/loops.toml", "--jobs", "1", "-q"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO / "src")},
        cwd=REPO,
    )
    assert r.returncode == 0, r.stderr
    _render(base_src, tmp_path / "before", batch)
    _render(REPO / "src", tmp_path / "after", batch)
    files = _files(tmp_path / "after")
    n_reports = len([p for p in (REPO / "sample_logs" / "expected").glob("*.json")]) - 1
    assert len([k for k in files if k.endswith(".page.html")]) == n_reports >= 13
    for name in FIGURES:  # the figure is there: inline on the page and in each format
        assert b"<svg" in files[f"{name}.figure.html"]
        assert files[f"{name}.png"].startswith(b"\x89PNG") and files[f"{name}.pdf"][:4] == b"%PDF"
    assert {"index.html", "help.txt", "batch/index.html"} <= files.keys()
    batch_pages = [k for k in files if k.startswith("batch/reports/") and k.endswith(".html")]
    assert len(batch_pages) == 2 and all(b"<svg" in files[k] for k in batch_pages)
    assert _differences(tmp_path / "before", tmp_path / "after") == []


def test_the_comparison_sees_one_changed_byte(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        (d / "sub").mkdir(parents=True)
        (d / "sub" / "page.html").write_bytes(b"<p>1.2345</p>\n<p>same</p>\n")
        (d / "catalog.sqlite-shm").write_bytes(os.urandom(8))  # left out
    assert _differences(a, b) == []
    (b / "sub" / "page.html").write_bytes(b"<p>1.2346</p>\n<p>same</p>\n")
    (b / "extra.svg").write_bytes(b"<svg/>")
    assert _differences(a, b) == [
        "extra.svg: only in b",
        "sub/page.html: differs at line 1: b'<p>1.2345</p>' != b'<p>1.2346</p>'",
    ]
