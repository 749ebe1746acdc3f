"""Issue 17, the post-mortem page and the batch index (relayid.html; ``analyze --html``,
``batch --html``), on simulated relay tests of known plants.

Unit tests (always run): the page parses, is self-contained (no script, no external
resource), holds the report's numbers as the page prints them (five significant digits,
``f"{x:.5g}"``), escapes hostile names, renders relayid's refusal as the report states it,
is written atomically; the batch index has a row per input x loop x test, a failed input as a
failed row with its error, links that resolve, and the loops' trends.

Browser tests: the page and the index in Debian's chromium, headless, through Playwright
(skipped with the reason where either is missing): no console error, no request but the file
itself, the key numbers in the rendered text, no horizontal overflow on a 390 px phone;
screenshots under the test's tmp folder."""

from __future__ import annotations

import datetime as dt
import math
import os
import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from helpers import example3_test, rel_err

import relayid
import relayid.testing as relayid_testing
from relayid.errors import ConfigError
from relayid.html import (
    fmt,
    page_html,
    write_batch_html,
    write_page,
)
from relayid.io import writers
from relayid.plant import Plant
from relayid.report import Report, read_report
from relayid.simulate import Relay, simulate

EPOCH = dt.datetime(2026, 3, 5, 8, 0, tzinfo=dt.timezone.utc)
PLANT = Plant.fopdt(1.0, 10.0, 2.0)
#: docs/html.md: "the page's five digits within 5e-5" of the true Ku
PAGE_DIGITS_TOL = 5e-5
#: names a user could give a signal or a file: each must show as text, never act as HTML
HOSTILE_U = "<script>alert(1)</script>"
HOSTILE_Y = 'PV" onmouseover="alert(2)'
HOSTILE_FILE = "<img src=x onerror=alert(3)>.csv"


def _sim(gain: float = 1.0):  # type: ignore[no-untyped-def]
    return example3_test(Plant.fopdt(gain, 10.0, 2.0))


@pytest.fixture(scope="module")
def sim():  # type: ignore[no-untyped-def]
    return _sim()


@pytest.fixture(scope="module")
def arrays(sim):  # type: ignore[no-untyped-def]
    kw = {"names": {"u": HOSTILE_U, "y": HOSTILE_Y}, "units": {"u": "%", "y": "degC"}}
    return (sim.t, sim.u, sim.y), {**kw, "name": HOSTILE_FILE}


@pytest.fixture(scope="module")
def report(arrays):  # type: ignore[no-untyped-def]
    args, kw = arrays
    return relayid.analyze_arrays(*args, **kw)


@pytest.fixture(scope="module")
def recording(arrays):  # type: ignore[no-untyped-def]
    args, kw = arrays
    return relayid.recording_from_arrays(*args, **kw)


@pytest.fixture(scope="module")
def page(report, recording, tmp_path_factory):  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("page") / "postmortem.html"
    write_page(report, path, recording=recording)
    return path


class _Doc(HTMLParser):
    """Every tag with its attributes, the text, and whether non-void elements nest."""

    VOID = {"meta", "link", "br", "img", "input", "hr", "col", "source", "wbr", "area"}

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.text: list[str] = []
        self.style = ""
        self._in: str | None = None
        self.key: dict[str, list[str]] = {}
        self._key: str | None = None
        self._depth = 0
        self.doctype = False

    def handle_decl(self, decl: str) -> None:
        self.doctype = self.doctype or decl.lower() == "doctype html"

    def handle_starttag(self, tag, attrs):  # type: ignore[no-untyped-def]
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag not in self.VOID:
            self.stack.append(tag)
        self._in = tag
        if "data-key" in a:  # the text of this element, to its end tag
            self._key, self._depth = a["data-key"], len(self.stack)
            self.key.setdefault(self._key or "", []).append("")

    def handle_startendtag(self, tag, attrs):  # type: ignore[no-untyped-def]
        self.tags.append((tag, dict(attrs)))

    def handle_endtag(self, tag):  # type: ignore[no-untyped-def]
        if tag in self.VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
            return
        self.stack.pop()
        if self._key is not None and len(self.stack) < self._depth:
            self._key = None

    def handle_data(self, data):  # type: ignore[no-untyped-def]
        if self._in == "style" and self.stack and self.stack[-1] == "style":
            self.style += data
        self.text.append(data)
        if self._key is not None:
            self.key[self._key][-1] += data


def _parse(text: str) -> _Doc:
    d = _Doc()
    d.feed(text)
    d.close()
    return d


def _assert_self_contained(text: str) -> _Doc:
    """Parses with every element closed in order; no script, no stylesheet link, no frame or
    object, no resource outside the file (src/href only to fragments or relative pages)."""
    d = _parse(text)
    assert d.doctype and not d.errors and not d.stack, (d.errors, d.stack)
    names = [t for t, _a in d.tags]
    for banned in ("script", "link", "iframe", "object", "embed", "img", "base"):
        assert banned not in names, banned
    assert names.count("style") == 1
    for tag, a in d.tags:
        for k, v in a.items():
            assert not k.startswith("on"), (tag, k)  # no event handler attribute
            if k in ("src", "href", "xlink:href", "action", "data", "poster"):
                assert v is not None and not re.match(r"(?i)\s*([a-z][a-z0-9+.-]*:|//)", v), (
                    tag,
                    k,
                    v,
                )
    assert "url(" not in d.style and "@import" not in d.style
    metas = [a for t, a in d.tags if t == "meta"]
    assert {"charset": "utf-8"} in metas
    assert any(a.get("name") == "viewport" for a in metas)
    assert "@media print" in d.style and "max-width" in d.style
    return d


def _shown(report) -> dict[str, str]:  # type: ignore[no-untyped-def]
    """Kp, Ku, wu of the first entry as the page prints them: the exact ultimate point."""
    est = report.estimates_frame(0).set_index("estimate")["value"]
    return {
        "Kp": f"{est['Kp']:.5g}",
        "Ku": f"{est['Ku_exact']:.5g}",
        "wu": f"{est['wu_exact']:.5g}",
    }


# ---------------------------------------------------------------------------- the page


def test_the_report_is_the_known_plants(report):
    """The numbers the page is checked against are right: README's claims for a noise-free
    FOPDT at a 10 ms scan (Kp within 4e-6; the exact ultimate point the plant's, 1e-6 as
    tests/test_frames.py asserts)."""
    est = report.estimates_frame(0).set_index("estimate")["value"]
    ku, wu = PLANT.ultimate()
    assert rel_err(est["Kp"], PLANT.dc_gain) < 4e-6
    assert rel_err(est["Ku_exact"], ku) < 1e-6
    assert rel_err(est["wu_exact"], wu) < 1e-6


def test_the_page_is_self_contained_html(page):
    text = page.read_text(encoding="utf-8")
    d = _assert_self_contained(text)
    svgs = [a for t, a in d.tags if t == "svg"]
    # the figure: one inline SVG scaled by its viewBox (html.parser lowercases attributes)
    assert len(svgs) == 1 and "viewbox" in svgs[0] and "width" not in svgs[0]
    assert "<?xml" not in text and "<!DOCTYPE svg" not in text and "<metadata>" not in text


def test_the_page_holds_the_reports_numbers(report, page):
    d = _parse(page.read_text(encoding="utf-8"))
    shown = _shown(report)
    for k, v in shown.items():
        assert d.key[k] == [v], (k, d.key.get(k), v)
    ku, _wu = PLANT.ultimate()
    assert float(shown["Ku"]) == pytest.approx(ku, rel=PAGE_DIGITS_TOL)  # 5 digits of the true Ku
    text = " ".join(" ".join(d.text).split())
    # every estimate with its interval, as the estimates table prints them
    for r in report.estimates_frame(0).itertuples():
        assert f"{r.value:.5g}" in text, r.estimate
        if not (math.isnan(r.ci95_low) or math.isnan(r.ci95_high)):
            assert f"[{r.ci95_low:.5g}, {r.ci95_high:.5g}]" in text, r.estimate
    # every model's parameters, the recommended one marked, and its reason
    for m in report.models(0):
        assert ", ".join(f"{k}={v:.5g}" for k, v in m.params.items()) in text
    best = report.recommended_model(0)
    assert best is not None and d.key["recommended"] == [f"{best.structure} ({best.method})"]
    assert report.tests[0]["recommended"]["reason"] in text
    # the tuning with its margins
    tun = report.tuning_frame(0)
    assert len(tun) > 0
    for r in tun.itertuples():
        assert f"{r.Kc:.4g}" in text and f"{r.gain_margin:.3g}" in text
    # the periods, the source's digest, the version and the schema
    assert f"{report.tests[0]['periods']['count']} settled periods used" in text
    assert report.source["sha256"] in text and len(report.source["sha256"]) == 64
    assert f"relayid {relayid.__version__}" in text and "relayid.report/1" in text
    for code in report.warnings_frame()["code"]:
        assert code in text


def test_hostile_names_are_text_not_html(report, page):
    text = page.read_text(encoding="utf-8")
    assert report.source["signals"]["u"] == HOSTILE_U  # the names did reach the report
    assert HOSTILE_U not in text and HOSTILE_FILE not in text
    # (a quote is harmless in text, as in the figure's <text>; in an attribute it would end
    # the value: _assert_self_contained finds no on* attribute)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "&lt;img src=x onerror=alert(3)&gt;.csv" in text
    assert "PV&quot; onmouseover=&quot;alert(2)" in text
    d = _assert_self_contained(text)  # (no script or img tag, no on* attribute)
    shown = " ".join(d.text)
    assert HOSTILE_U in shown and HOSTILE_FILE in shown  # shown as the text they are


def test_undecodable_bytes_of_a_file_name_show_as_replacement_characters(report):
    """A file name with bytes that are not UTF-8 reaches Python as lone surrogates
    (``os.fsdecode``): the page shows U+FFFD and is still valid UTF-8."""
    name = os.fsdecode(b"caf\xe9 <b>.csv")
    d = report.to_dict()
    text = page_html(Report.from_dict({**d, "source": {**d["source"], "path": name}}))
    assert "caf\ufffd &lt;b&gt;.csv" in text
    text.encode("utf-8")  # (would raise on a lone surrogate)


def test_a_recording_with_two_tests_has_a_section_and_a_figure_each(tmp_path):
    """Two relay tests one after the other (gains 1 and 1.5): one section per test, each with
    its figure, its anchor and its own numbers."""
    ts, us, ys, off = [], [], [], 0.0
    for gain in (1.0, 1.5):
        s = simulate(
            Plant.fopdt(gain, 10.0, 2.0),
            Relay(1.0, 0.05),
            duration=60,
            scan_time=0.02,
            u0=50.0,
            y0=20.0,
            pre_time=20.0,
            post_time=80.0,
        )
        ts.append(s.t + off)
        us.append(s.u)
        ys.append(s.y)
        off = float(ts[-1][-1]) + 0.02
    t, u, y = (np.concatenate(a) for a in (ts, us, ys))
    rep = relayid.analyze_arrays(t, u, y, name="two.csv")
    assert [(e["test"], e["phase"]) for e in rep.tests] == [(0, 0), (1, 0)]
    path = write_page(rep, tmp_path / "two.html", recording=relayid.recording_from_arrays(t, u, y))
    d = _assert_self_contained(Path(path).read_text(encoding="utf-8"))
    ids = {a.get("id") for _t, a in d.tags}
    assert {"test-0", "test-1", "test-0-phase-0", "test-1-phase-0"} <= ids
    assert sum(1 for t_, _a in d.tags if t_ == "figure") == 2
    est = rep.estimates_frame().set_index(["test", "estimate"])["value"]
    assert d.key["Kp"] == [f"{est[(k, 'Kp')]:.5g}" for k in (0, 1)]
    assert d.key["Ku"] == [f"{est[(k, 'Ku_exact')]:.5g}" for k in (0, 1)]
    ku, _wu = PLANT.ultimate()
    assert rel_err(est[(1, "Ku_exact")], ku / 1.5) < 1e-3  # the second plant's (sanity bound)


def test_a_refusal_is_rendered_as_the_report_states_it(tmp_path):
    """A plant with an inverse response (no FOPDT or SOPDT replays its test, as in
    tests/test_sampling.py): the report recommends nothing, and neither does the page; it gives
    the report's reason and the ultimate-point tuning only."""
    plant = Plant((-5.0, 1.0), (30.0, 13.0, 1.0), 2.0, 1.0)
    ku, wu = plant.ultimate()
    pu = 2 * math.pi / wu
    sim = simulate(
        plant,
        Relay(h=1, delta_i=0.25 * 4 / (math.pi * ku)),
        duration=12 * pu,
        scan_time=pu / 200,
        pre_time=3 * pu,
        u0=50.0,
        y0=20.0,
    )
    rep = relayid.analyze_arrays(sim.t, sim.u, sim.y, name="inverse")
    entry = rep.tests[0]
    assert entry["recommended"] is None and rep.recommended_model(0) is None
    text = page_html(rep)
    d = _assert_self_contained(text)
    flat = " ".join(" ".join(d.text).split())
    assert "No model is recommended" in flat and "Recommended model" not in flat
    assert "recommended" not in d.key
    assert " ".join(str(entry["trust"]["reason"]).split()) in flat
    assert "no-trusted-model" in flat
    rows = rep.tuning_frame(0)
    assert len(rows) and set(rows["source"]) == {"ultimate"}
    # the ultimate point the rules use, as the report names it (measured: no trusted model)
    point = entry["tuning"]["ultimate_point"]
    assert point.startswith("the measured ultimate point") and point in flat
    assert rows["gain_margin"].isna().all()  # no margins without a model
    fails = [a for t, a in d.tags if t == "span" and a.get("class") == "fail"]
    assert fails  # the failed checks are shown as failed


def test_the_page_says_so_without_matplotlib(report, recording, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` fails
    path = write_page(report, tmp_path / "p.html", recording=recording)
    text = Path(path).read_text(encoding="utf-8")
    assert "matplotlib is not installed" in text and "<svg" not in text
    d = _assert_self_contained(text)
    assert d.key["Ku"] == [_shown(report)["Ku"]]


def test_the_page_is_written_atomically(report, tmp_path, monkeypatch):
    # a folder as the target: refused, nothing written
    (tmp_path / "dir.html").mkdir()
    with pytest.raises(ConfigError, match=r"dir\.html: is a folder"):
        write_page(report, tmp_path / "dir.html")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.html"]
    # the disk fails while the page is synced: the old page stays whole, no temporary file
    target = tmp_path / "page.html"
    target.write_text("old page", encoding="utf-8")

    def _full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", _full)
    with pytest.raises(ConfigError, match=r"page\.html: cannot write the page \(No space left"):
        write_page(report, target)
    assert target.read_text(encoding="utf-8") == "old page"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.html", "page.html"]


def test_a_report_read_back_from_its_json_gives_the_same_page(report, tmp_path):
    path = tmp_path / "r.json"
    relayid.write_report(report, path)
    back, d = read_report(path)
    assert page_html(back, relayid_version=d["relayid_version"]) == page_html(report)
    (tmp_path / "bad.json").write_text('{"schema": "other/1"}', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.json: not a relayid report"):
        read_report(tmp_path / "bad.json")


def test_fmt_prints_five_significant_digits():
    assert fmt(8.502449) == "8.5024" and fmt(1.0) == "1" and fmt(12345678.0) == "1.2346e+07"
    assert fmt(None) == fmt(float("nan")) == fmt(np.float64("inf")) == "\u2013"
    assert fmt(np.int64(17)) == "17" and fmt(True) == "yes"


# ---------------------------------------------------------------------------- the CLI


@pytest.fixture(scope="module")
def csv_log(sim, tmp_path_factory):  # type: ignore[no-untyped-def]
    p = tmp_path_factory.mktemp("log") / "tic101.csv"
    writers.write_csv(p, {"TIC101.OP": (sim.t, sim.u), "TIC101.PV": (sim.t, sim.y)}, EPOCH)
    return p


def test_analyze_html_writes_the_page(run_cli, csv_log, tmp_path):
    out, page = tmp_path / "r.json", tmp_path / "sub" / "r.html"
    rc, stdout, stderr = run_cli("analyze", csv_log, "-o", out, "--html", page)
    assert rc == 0 and stdout == "" and f"wrote the page {page}" in stderr
    back, _d = read_report(out)
    d = _assert_self_contained(page.read_text(encoding="utf-8"))
    assert d.key["Ku"] == [_shown(back)["Ku"]] and d.key["Kp"] == [_shown(back)["Kp"]]
    assert str(csv_log) in " ".join(d.text)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "sub"]


def test_analyze_html_refuses_a_folder_before_any_work(run_cli, csv_log, tmp_path):
    (tmp_path / "p.html").mkdir()
    rc, stdout, stderr = run_cli(
        "analyze", csv_log, "-o", tmp_path / "r.json", "--html", tmp_path / "p.html"
    )
    assert rc == 2 and stdout == ""
    assert stderr.count("\n") == 1 and "p.html: is a folder" in stderr
    assert "Traceback" not in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.html"]


# ---------------------------------------------------------------------------- the batch index


@pytest.fixture(scope="module")
def batch_out(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Two recordings of one loop (gains 1 and 1.5, a day apart) and a log with no relay test
    in it, through ``relayid batch --html``."""
    from relayid.cli import main

    d = tmp_path_factory.mktemp("batch")
    inp = d / "in"
    inp.mkdir()
    for name, gain, day in (("monday.csv", 1.0, 0), ("tuesday.csv", 1.5, 1)):
        s = _sim(gain)
        writers.write_csv(
            inp / name,
            {"TIC101.OP": (s.t, s.u), "TIC101.PV": (s.t, s.y)},
            EPOCH + dt.timedelta(days=day),
        )
    t = np.arange(0, 60, 0.1)
    flat = np.full_like(t, 50.0)
    writers.write_csv(inp / "flat.csv", {"TIC101.OP": (t, flat), "TIC101.PV": (t, flat)}, EPOCH)
    out = d / "out"
    rc = main(["batch", str(inp), "--out", str(out), "--html", "--jobs", "1", "-q"])
    return rc, out


def test_the_batch_index_has_every_row_and_a_failed_one(batch_out):
    rc, out = batch_out
    assert rc == 1  # one input failed; the index is still written
    text = (out / "index.html").read_text(encoding="utf-8")
    d = _assert_self_contained(text)
    summary = relayid.read_summary(out)
    assert len(summary) == 3
    flat = " ".join(" ".join(d.text).split())
    failed = summary[summary["status"] == "failed"]
    assert list(failed["input"].str.endswith("flat.csv")) == [True]
    error = str(failed["error"].iloc[0])
    path, _, why = error.partition(": ")
    assert path.endswith("flat.csv") and " ".join(why.split()) in flat
    assert flat.count("flat.csv") == 1  # the input's name, not repeated in its error
    ok = summary[summary["status"] == "ok"].sort_values("input")
    assert d.key["Kp"] == [f"{v:.5g}" for v in summary[summary["status"] == "ok"]["Kp"]]
    for r in ok.itertuples():
        assert f"{r.Ku:.5g}" in d.key["Ku"] and f"{r.wu:.5g}" in d.key["wu"]
    # Kp of the two recordings: the plants' gains (README: 4e-6 at a 10 ms scan)
    assert rel_err(ok["Kp"].iloc[0], 1.0) < 4e-6 and rel_err(ok["Kp"].iloc[1], 1.5) < 4e-6


def test_the_batch_links_resolve_and_the_pages_hold_the_reports(batch_out):
    _rc, out = batch_out
    d = _parse((out / "index.html").read_text(encoding="utf-8"))
    links = [a["href"] for t, a in d.tags if t == "a" and a.get("href")]
    # each ok row: its "page" link and its input's name, both to the test on its page
    assert len(links) == 4 and len(set(links)) == 2
    for href in sorted(set(links)):
        rel, _, frag = href.partition("#")
        page = out / rel
        assert page.is_file() and page.parent == out / "reports" and frag == "test-0"
        ptext = page.read_text(encoding="utf-8")
        pd_ = _assert_self_contained(ptext)
        assert any(a.get("id") == frag for _t, a in pd_.tags)
        rep, _d = read_report(page.with_suffix(".json"))
        assert pd_.key["Ku"] == [_shown(rep)["Ku"]]
        back = [a["href"] for t, a in pd_.tags if t == "a"]
        assert back == ["../index.html"]
        assert "<svg" in ptext  # the figure (matplotlib is a test extra)


def test_the_batch_index_shows_each_loops_trend(batch_out):
    _rc, out = batch_out
    text = (out / "index.html").read_text(encoding="utf-8")
    h = relayid.history_frame(out, "default")
    ok = h[h["status"] == "ok"]
    assert len(ok) == 2
    first, last = (f"{v:.5g}" for v in (ok["Kp"].iloc[0], ok["Kp"].iloc[-1]))
    assert first == "1" and last == "1.5"
    d = _parse(text)
    trends = [a for t, a in d.tags if t == "svg" and "trend" in (a.get("class") or "")]
    assert len(trends) == 3  # Kp, Ku and Ku exact of the one loop
    assert "Ku_exact of loop default" in (trends[2].get("aria-label") or "")
    assert f"first {first}, last {last}" in (trends[0].get("aria-label") or "")
    assert "+50 %" in " ".join(d.text)  # Kp's change since the first test


def _trend_ys(svg: str) -> list[float]:
    d = _parse(svg)
    return [float(a["cy"]) for t, a in d.tags if t == "circle"]


def test_a_trend_of_a_tenth_of_a_percent_is_a_small_step_on_a_labelled_axis():
    """Issue 34: the trend lines had no axis, and each was scaled to its own range, so that
    1.000 -> 1.001 went from the bottom of the box to its top."""
    from relayid.html import TREND_MIN_SPAN, trend_svg

    svg = trend_svg([1.0, 1.0005, 1.001], "Kp")
    ys = _trend_ys(svg)
    height = 40 - 2 * 5  # the plot's height inside its padding
    # 0.1 % of a scale of 2 %: 1/20 of the height
    # (the points are drawn to 0.1 px)
    assert ys[0] - ys[-1] == pytest.approx(height * 0.001 / TREND_MIN_SPAN / 1.001, abs=0.11)
    d = _parse(svg)
    labels = [x for x in d.text if x.strip()]
    # the axis' bottom and top: the values' middle -+ 1 % of their size
    assert labels[-2:] == [f"{1.0005 + 0.01 * 1.001:.5g}", f"{1.0005 - 0.01 * 1.001:.5g}"]
    assert "the axis from 0.99049 to 1.0105" in svg
    # a change larger than the minimum span fills the box: 1 -> 1.5 from bottom to top
    big = _trend_ys(trend_svg([1.0, 1.5], "Kp"))
    assert big[0] - big[1] == pytest.approx(height, abs=0.11)


def test_write_batch_html_keeps_pages_newer_than_their_reports(batch_out):
    _rc, out = batch_out
    res = write_batch_html(out, figures=False)
    assert len(res.kept) == 2 and res.pages == [] and res.errors == []
    res = write_batch_html(out, force=True, figures=False)
    assert len(res.pages) == 2
    text = (out / "reports").joinpath(Path(res.pages[0]).name).read_text(encoding="utf-8")
    assert "matplotlib is not installed" in text  # figures=False: said as without matplotlib


# ---------------------------------------------------------------------------- in a browser

CHROMIUM, ARGS = relayid_testing.CHROMIUM, relayid_testing.CHROMIUM_ARGS


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing (Debian: apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("the Python package playwright is not installed (pip install playwright)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _render(browser, path: Path, shots: Path, name: str) -> tuple[str, list[str]]:  # type: ignore[no-untyped-def]
    """Load ``path`` by its file:// URL on a desktop and on a phone viewport; returns the
    rendered text of the body and the requests made.  Asserts no console error, no page error,
    no dialog, and no horizontal overflow on the phone."""
    url = path.resolve().as_uri()
    requests: list[str] = []
    problems: list[str] = []
    text = ""
    for label, viewport in (("desktop", (1280, 900)), ("phone", (390, 844))):
        page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        page.on("request", lambda r: requests.append(r.url))
        page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(str(e)))
        page.on("dialog", lambda dlg: (problems.append(f"dialog {dlg.message}"), dlg.dismiss()))
        page.goto(url, wait_until="load")
        if label == "desktop":
            text = page.inner_text("body")
        else:
            sw, iw = page.evaluate("[document.documentElement.scrollWidth, window.innerWidth]")
            assert sw <= iw + 1, (name, sw, iw)
        page.screenshot(path=str(shots / f"{name}-{label}.png"), full_page=True)
        page.close()
    assert problems == [], problems
    return text, requests


def test_the_page_in_chromium(browser, report, page, tmp_path):
    text, requests = _render(browser, page, tmp_path, "page")
    assert requests == [page.resolve().as_uri()] * 2  # the file itself, once per viewport
    for k, v in _shown(report).items():
        assert v in text, (k, v)
    assert HOSTILE_U in text  # as text
    assert (tmp_path / "page-phone.png").stat().st_size > 10_000
    # printed: the scroll boxes open up (no table cut at the paper's edge), and a PDF is made
    p = browser.new_page()
    p.goto(page.resolve().as_uri())
    p.emulate_media(media="print")
    overflow = p.evaluate(
        "[...document.querySelectorAll('.scroll')].map(e => getComputedStyle(e).overflowX)"
    )
    assert overflow and set(overflow) == {"visible"}
    p.pdf(path=str(tmp_path / "page.pdf"), format="A4")
    p.close()
    assert (tmp_path / "page.pdf").read_bytes()[:5] == b"%PDF-"


def test_the_batch_index_in_chromium(browser, batch_out, tmp_path):
    _rc, out = batch_out
    index = out / "index.html"
    text, requests = _render(browser, index, tmp_path, "index")
    assert requests == [index.resolve().as_uri()] * 2
    summary = relayid.read_summary(out)
    for r in summary[summary["status"] == "ok"].itertuples():
        for v in (r.Kp, r.Ku, r.wu):
            assert f"{v:.5g}" in text
    assert "failed" in text
    # the first link opens the test on its page
    page = browser.new_page()
    page.goto(index.resolve().as_uri())
    page.click("a >> nth=0")
    page.wait_for_load_state("load")
    assert page.url.endswith(".html#test-0") and "/reports/" in page.url
    assert "Relay test post-mortem" in page.inner_text("body")
    page.close()


def test_the_batch_index_links_are_visible_at_1280_px(browser, batch_out):
    """Issue 34: at 1600 px the "page" link was the last column, off-screen in a table that
    scrolls sideways; now the status and page come first and the input's name is a link."""
    _rc, out = batch_out
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.goto((out / "index.html").resolve().as_uri())
    heads = page.locator("table.index th").all_inner_texts()
    assert heads[:3] == ["status", "page", "input"]
    links = page.locator("table.index td a")
    assert links.count() == 4  # two ok rows: "page" and the input's name each
    for k in range(links.count()):
        a = links.nth(k)
        assert a.is_visible()
        box = a.bounding_box()
        scroll = a.evaluate("e => e.closest('.scroll').getBoundingClientRect().right")
        # inside the window and inside the table's scroll box without scrolling it
        assert box is not None and 0 <= box["x"] and box["x"] + box["width"] <= min(1280, scroll)
    names = page.locator("table.index td a.input").all_inner_texts()
    assert sorted(n.rsplit("/", 1)[-1] for n in names) == ["monday.csv", "tuesday.csv"]
    page.close()
