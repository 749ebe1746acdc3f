"""Historian exports as plants write them (issue 34): title lines holding delimiters above the
header (``PI DataLink export;;``), and tag names the automatic signal picking must find:
``TIC101_OP``/``TIC101_PV``, ``TIC-101 OP``/``TIC-101 PV``, PI AF paths that all end in
``.PV`` (``U21_TIC101/OUT.PV``, ``U21_TIC101/PV.PV``)."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

import relayid.io as rio
from relayid.errors import SignalNotFoundError
from relayid.io.roles import resolve_roles
from relayid.io.tabular.csv import dialect

UTC = dt.timezone.utc
T0 = dt.datetime(2026, 3, 1, 9, 0, tzinfo=UTC)


def _export(path, names, titles, *, delim=";", n=30, unnamed_time=False):
    """A wide export: ``titles`` lines, the header (time first), ``n`` rows of u = 50 + k % 3
    and y = 20 + k / 10 (decimal commas with ``;``), one a second from T0."""
    dec = "," if delim == ";" else "."
    lines = list(titles)
    lines.append(delim.join(["" if unnamed_time else "Timestamp", *names]))
    for k in range(n):
        when = (T0 + dt.timedelta(seconds=k)).strftime("%Y-%m-%d %H:%M:%S")
        u, y = f"{50 + k % 3}", f"{20 + k / 10:.1f}".replace(".", dec)
        extra = [f"{7 + k}"] * (len(names) - 2)
        lines.append(delim.join([when, u, y, *extra]))
    path.write_text("\n".join(lines) + "\n")
    return path


# -- title rows ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "titles",
    [
        ["PI DataLink export;;"],
        ["PI DataLink export;;", "Server: PISRV01;;", "Start: 01-Mar-2026 09:00:00;;"],
        ["PI DataLink export;;", "", "Interval: 1 s;;"],
    ],
    ids=["one", "three", "with-a-blank"],
)
def test_title_lines_with_delimiters_are_not_the_header(tmp_path, titles):
    p = _export(tmp_path / "pi.csv", ["TIC101.OP", "TIC101.PV"], titles)
    d = dialect(str(p))
    assert d.names == ["Timestamp", "TIC101.OP", "TIC101.PV"]
    assert d.decimal == ","
    rec = rio.read(p)
    assert (rec.u.name, rec.y.name) == ("TIC101.OP", "TIC101.PV")
    k = np.arange(30)
    assert rec.u.values.tolist() == (50 + k % 3).astype(float).tolist()
    np.testing.assert_allclose(rec.y.values, 20 + k / 10, rtol=0, atol=1e-12)
    assert rec.epoch == T0 and rec.y.t[-1] == 29.0
    n = sum(1 for t in titles if t)
    [w] = [w for w in rec.warnings if w.code == "junk-lines-skipped"]
    assert f"{n} before the header" in w.message


def test_a_header_with_an_unnamed_time_column_is_still_the_header(tmp_path):
    p = _export(tmp_path / "idx.csv", ["u", "y"], [], unnamed_time=True, delim=",")
    d = dialect(str(p))
    assert d.header and d.names[1:] == ["u", "y"] and d.skip_rows == 0


def test_title_rows_over_a_file_without_a_header_stay_as_before(tmp_path):
    """Under the titles data, no header: nothing is taken off (the first row is the header)."""
    p = tmp_path / "h.csv"
    p.write_text("Export;;\n" + "".join(f"{k};{k + 1};{k + 2}\n" for k in range(20)))
    d = dialect(str(p))
    assert d.names == ["Export", "", ""]


# -- signal names ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("names", "want"),
    [
        (["TIC101_OP", "TIC101_PV"], ("TIC101_OP", "TIC101_PV", None)),
        (["TIC101_OP", "TIC101_PV", "TIC101_SP"], ("TIC101_OP", "TIC101_PV", "TIC101_SP")),
        (["TIC-101 OP", "TIC-101 PV", "TIC-101 SP"], ("TIC-101 OP", "TIC-101 PV", "TIC-101 SP")),
        (
            ["U21_TIC101/OUT.PV", "U21_TIC101/PV.PV", "U21_TIC101/SP.PV"],
            ("U21_TIC101/OUT.PV", "U21_TIC101/PV.PV", "U21_TIC101/SP.PV"),
        ),
        (["FIC7_MV", "FIC7_CV"], ("FIC7_MV", "FIC7_CV", None)),
        # the older rules still come first
        (["TIC101.OP", "TIC101.PV"], ("TIC101.OP", "TIC101.PV", None)),
        (["/loop1/pid.OP", "/loop1/pid.PV"], ("/loop1/pid.OP", "/loop1/pid.PV", None)),
    ],
    ids=["underscore", "underscore-sp", "dash-space", "af-path-pv", "mv-cv", "dot", "topic"],
)
def test_signal_picking_finds_each_naming_style(names, want):
    got, notes = resolve_roles(names + ["TT200"], {"u": None, "y": None, "sp": None}, path="f")
    assert (got["u"], got["y"], got.get("sp")) == want
    assert notes[0].startswith("picked --u")


@pytest.mark.parametrize(
    ("names", "what"),
    [
        (["TIC101_OP", "TIC101_PV", "TIC102_OP", "TIC102_PV"], "several pairs match"),
        (["TIC101_OP", "FIC200_PV"], "no conventional pair"),  # two loops' names: no pair
        (["A/OUT.PV", "B/PV.PV"], "no conventional pair"),
    ],
    ids=["two-loops", "other-loop", "af-two-elements"],
)
def test_signal_picking_does_not_guess_across_loops(names, what):
    with pytest.raises(SignalNotFoundError, match=what):
        resolve_roles(names, {"u": None, "y": None, "sp": None}, path="f")


def test_a_given_u_picks_its_loops_y():
    got, _ = resolve_roles(
        ["TIC101_OP", "TIC101_PV", "TIC102_OP", "TIC102_PV"],
        {"u": "TIC102_OP", "y": None, "sp": None},
        path="f",
    )
    assert got["y"] == "TIC102_PV"


@pytest.mark.parametrize(
    "names",
    [["TIC101_OP", "TIC101_PV"], ["TIC-101 OP", "TIC-101 PV"], ["U21/OUT.PV", "U21/PV.PV"]],
    ids=["underscore", "dash-space", "af-path-pv"],
)
def test_a_titled_export_with_these_names_reads_without_naming_them(tmp_path, names):
    p = _export(tmp_path / "x.csv", names, ["PI DataLink export;;"])
    rec = rio.read(p)
    assert (rec.u.name, rec.y.name) == tuple(names)
    assert rec.u.values[:3].tolist() == [50.0, 51.0, 52.0]
