"""Issue 34's rough edges (the part of the ``plant`` branch): panel 1's legends clear of the
traces, the rejected stretches said whole, batch failure lines that do not repeat the path,
a short ``repr`` of a report, Python errors that name parameters, plurals."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
EX4 = REPO / "sample_logs" / "ex4_sopdt.csv"


@pytest.fixture(scope="module")
def ex4():
    from relayid.analyze import analyze
    from relayid.io import read

    rec = read(EX4)
    return analyze(rec), rec


def _panel1(fig):
    titled = [a for a in fig.axes if a.get_title(loc="left").startswith("(1)")]
    (ay,) = titled
    au = next(a for a in fig.axes if a is not ay and a.get_shared_x_axes().joined(a, ay))
    return ay, au


def test_panel_1s_legends_lie_above_every_trace(ex4):
    """The legends covered the peaks of y and the rising switches of u (issue 34): each axis
    now reaches high enough that its data stay below its legend."""
    pytest.importorskip("matplotlib")
    from relayid.plot import make_figures

    report, rec = ex4
    [fig] = make_figures(report.to_dict(), rec)
    ay, au = _panel1(fig)
    for ax in (ay, au):
        leg = ax.get_legend()
        assert leg is not None
        bottom = leg.get_window_extent().y0  # [px]
        for line in ax.get_lines():
            if line.get_transform() != ax.transData:
                continue  # axvline/axhline: spans of the axes
            xy = np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float)
            xy = xy[np.isfinite(xy).all(axis=1)]
            x0, x1 = ax.get_xlim()
            xy = xy[(xy[:, 0] >= x0) & (xy[:, 0] <= x1)]
            if not len(xy):
                continue
            top = ax.transData.transform(xy)[:, 1].max()
            assert top < bottom, (line.get_label(), top, bottom)


def test_the_rejected_stretches_are_listed_whole_not_cut(ex4):
    pytest.importorskip("matplotlib")
    from relayid.plot import make_figures

    report, rec = ex4
    d = report.to_dict()
    t = d["tests"][0]
    # twelve long reasons: one line of 190 characters held two and a half of them
    why = "start-up: not settled (fundamental amplitude 0.1712 vs settled 0.1806), a long reason"
    t["periods"]["rejected"] = [
        {"index": k, "start_s": 30.0 + k, "end_s": 31.0 + k, "reason": why} for k in range(12)
    ]
    [fig] = make_figures(copy.deepcopy(d), rec)
    footer = [x.get_text() for x in fig.texts]
    rejected = [x for x in footer if x.startswith("rejected:") or x.startswith("    ")]
    text = " ".join(x.strip() for x in rejected)
    assert not any(x.endswith("…") for x in rejected)
    shown = [k for k in range(12) if f"R{k + 1} " in text]
    more = 12 - len(shown)
    assert shown == list(range(len(shown))) and len(shown) >= 3
    if more:  # what did not fit is counted, not cut off
        assert f"and {more} more (see the report's periods.rejected)" in text
    assert all(len(x) <= 190 for x in footer)


def test_a_batch_failure_line_names_the_input_once(tmp_path, run_cli):
    inp = tmp_path / "in"
    inp.mkdir()
    (inp / "junk.csv").write_text("a,b\n1,2\n3,4\n")
    rc, _out, err = run_cli("batch", inp, "--out", tmp_path / "o", "--jobs", "1")
    assert rc == 1
    (line,) = [ln for ln in err.splitlines() if " failed default " in ln]
    assert line.count("junk.csv") == 1, line
    assert "cannot pick u/y" in line


def test_without_path_keeps_an_error_about_another_file():
    from relayid.batch.progress import without_path

    assert without_path("in/a.csv: bad", "in/a.csv") == "bad"
    assert without_path("/elsewhere/b.csv: bad", "in/a.csv") == "/elsewhere/b.csv: bad"
    assert without_path("no colon here", "in/a.csv") == "no colon here"


def test_print_report_is_one_line_not_kilobytes(ex4):
    report, _rec = ex4
    text = str(report)
    assert len(report.to_json()) > 20_000
    assert "\n" not in text and len(text) < 300
    assert text.startswith("<relayid Report of ") and "ex4_sopdt.csv" in text
    assert "1 relay test analysed" in text
    t = report.test(0)
    kp = t.estimates["Kp"].value
    assert repr(t) == str(t) and f"Kp {kp:.5g}" in repr(t)
    assert f"Ku exact {t.ultimate.Ku:.5g}" in repr(t) and "sopdt (output-error)" in repr(t)


def test_python_errors_name_the_parameter_not_a_flag(tmp_path):
    import relayid
    from relayid.errors import SignalNotFoundError

    p = tmp_path / "w.csv"
    p.write_text("time,OP,PV\n0,1,2\n1,1,2\n")
    with pytest.raises(SignalNotFoundError, match=r"no signal 'nope' for u; it has") as e:
        relayid.read(p, u="nope", y="PV")
    assert "--" not in str(e.value)
    q = tmp_path / "ab.csv"
    q.write_text("time,a,b\n0,1,2\n1,1,2\n")
    with pytest.raises(SignalNotFoundError, match=r"cannot pick u/y") as e:
        relayid.read(q)
    assert "--" not in str(e.value)


def test_counts_are_said_in_their_number(run_cli):
    from relayid._words import count

    assert count(1, "relay test") == "1 relay test" and count(4, "relay test") == "4 relay tests"
    assert count(1, "entry", "entries") == "1 entry"


def test_the_docs_transcript_is_what_relayid_prints():
    """docs/report.md's transcript was out of date (issue 34); it is now made by a script,
    and this says when it needs making again."""
    import sys

    sys.path.insert(0, str(REPO / "scripts"))
    from make_report_transcript import main

    assert main(["--check"]) == 0, "run: python scripts/make_report_transcript.py"
