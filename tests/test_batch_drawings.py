"""A batch's figures and pages are drawn by the workers from the recording they read (issue
16), not by a second pass that reads every recording again: the files are the ones the second
pass would write (byte for byte), and the second pass then writes none."""

from __future__ import annotations

import shutil

import pytest
from helpers import REPO

pytest.importorskip("matplotlib")

from relayid.batch import run_batch  # noqa: E402
from relayid.html import write_batch_html  # noqa: E402
from relayid.plot import plot_batch  # noqa: E402

LOGS = [REPO / "sample_logs" / n for n in ("ex3_fopdt.csv", "ex4_sopdt.csv")]


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):  # type: ignore[no-untyped-def]
    src = tmp_path_factory.mktemp("in")
    for p in LOGS:
        shutil.copy(p, src / p.name)
    out = tmp_path_factory.mktemp("out")
    res = run_batch([src], out, jobs=2, progress="quiet", plots=True, html=True)
    return out, res


def test_the_workers_draw_each_reports_figure_and_page(drawn):
    out, res = drawn
    assert res.ok == 2 and res.output_errors == []
    figs = sorted(p.name for p in (out / "figures").iterdir())
    reps = sorted(p.stem for p in (out / "reports").glob("*.json"))
    assert figs == [r + ".png" for r in reps]
    pages = sorted(p.stem for p in (out / "reports").glob("*.html"))
    assert pages == reps
    assert sorted(res.drawn) == sorted(
        [str(out / "figures" / f) for f in figs]
        + [str(out / "reports" / (p + ".html")) for p in pages]
    )
    for r in reps:  # each drawing is newer than its report: the second pass keeps it
        rep = out / "reports" / (r + ".json")
        assert (out / "figures" / (r + ".png")).stat().st_mtime_ns >= rep.stat().st_mtime_ns
        assert (out / "reports" / (r + ".html")).stat().st_mtime_ns >= rep.stat().st_mtime_ns


def test_the_second_pass_writes_nothing_and_would_write_the_same(drawn, tmp_path):
    out, res = drawn
    written, errors = plot_batch(res.rows, out)
    assert written == [] and errors == []
    pages = write_batch_html(out)
    assert pages.pages == [] and len(pages.kept) == 2 and pages.errors == []
    # drawn again by the second pass (reading the recordings again): the same bytes
    copy = tmp_path / "again"
    shutil.copytree(out, copy)
    written, errors = plot_batch(res.rows, copy, force=True)
    assert len(written) == 2 and errors == []
    for f in written:
        name = f.split("/")[-1]
        assert (copy / "figures" / name).read_bytes() == (out / "figures" / name).read_bytes()
    again = write_batch_html(copy, force=True)
    assert len(again.pages) == 2
    for p in again.pages:
        name = p.split("/")[-1]
        assert (copy / "reports" / name).read_text() == (out / "reports" / name).read_text()
