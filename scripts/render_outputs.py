"""Render what relayid's output modules make of the committed sample reports, into a folder
(issue 37): the split of ``html``, ``plot``, ``report`` and ``cli`` into modules moved code
only, so a tree before the split and one after must write the same files, byte for byte.
tests/test_outputs_unchanged.py runs this script with both trees and compares the folders.

    python scripts/render_outputs.py OUT [--figures NAME ...] [--batch DIR]

For each report ``sample_logs/expected/NAME.json`` it writes, in OUT:

- ``NAME.json``: the report read back and written again (``Report.from_dict(d).to_json()``);
- ``NAME.summary.txt``: the terminal summary (``relayid.report.format_summary``);
- ``NAME.tune.txt``, ``NAME.tune.json``: ``relayid tune NAME.json`` (tables, ``--json``);
- ``NAME.page.html``: the post-mortem page without the recording (its note instead of the
  figure) and ``NAME.batch.html``: the page as a batch's worker makes it (``batch_page``);
- with ``--figures NAME`` (``all``: every report), from the recording the report names: the
  page with its inline SVG figure (``NAME.figure.html``) and the figure as ``NAME.svg``,
  ``NAME.png`` and ``NAME.pdf`` (``plot_report``; ``SOURCE_DATE_EPOCH`` fixes the PDF's date
  and ``svg.hashsalt`` the SVG's ids).

And ``index.html``: the batch index (``relayid.html.index_html``) of every report as one row
of its loop, a failed row and the ``Kp`` trends of each loop; ``help.txt``: ``relayid --help``
and each subcommand's; with ``--batch DIR`` (a ``relayid batch`` output folder), a copy of it
in ``OUT/batch`` with its ``index.html`` and pages written (``write_batch_html``, the figures
drawn from the recordings read with ``sample_logs/loops.toml``).
Run from the repository root, with the tree to render first on ``PYTHONPATH``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = ROOT / "sample_logs" / "expected"
SUBCOMMANDS = ("analyze", "signals", "simulate", "batch", "history", "tune", "tests", "compare")


def _reports() -> list[Path]:
    return sorted(p for p in EXPECTED.glob("*.json") if p.name != "truth.json")


def _cli(argv: list[str]) -> str:
    """What ``relayid ARGV`` prints on stdout (its exit status appended)."""
    from relayid.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as e:  # --help
            rc = e.code
    return f"{out.getvalue()}{err.getvalue()}[exit {rc}]\n"


def _none(row: dict) -> dict:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


def _loop(name: str) -> str:
    return name.split(".")[0]


def _report_files(out: Path, path: Path, figures: bool) -> None:
    from relayid.html import batch_page, page_html, write_page
    from relayid.report import Report, format_summary, read_report, read_source

    name = path.name[: -len(".json")]
    rep, d = read_report(path)
    (out / f"{name}.json").write_text(Report.from_dict(d).to_json())
    (out / f"{name}.summary.txt").write_text(format_summary(d))
    (out / f"{name}.tune.txt").write_text(_cli(["tune", str(path)]))
    (out / f"{name}.tune.json").write_text(_cli(["tune", str(path), "--json"]))
    note = "The figure is not included: the recording was not given."
    (out / f"{name}.page.html").write_text(page_html(rep, figure_note=note))
    (out / f"{name}.batch.html").write_text(batch_page(rep, None, _loop(name)))
    if figures:
        import matplotlib

        from relayid.plot import plot_report

        matplotlib.rcParams["svg.hashsalt"] = "render_outputs"  # the SVG's ids, reproducible

        rec = read_source(d)
        write_page(rep, out / f"{name}.figure.html", recording=rec, loop=_loop(name))
        for suffix in (".svg", ".png", ".pdf"):
            plot_report(d, rec, out / f"{name}{suffix}", loop=_loop(name))


def _index(out: Path) -> None:
    from relayid.html import index_html, page_rel, trend_svg
    from relayid.report import read_report

    rows, reports, pages, kp = [], {}, {}, {}
    for path in _reports():
        name = path.name[: -len(".json")]
        rep, d = read_report(path)
        rel = f"reports/{name}.json"
        for r in rep.to_frame(_loop(name)).to_dict("records"):
            rows.append({**_none(r), "report": rel})
            kp.setdefault(_loop(name), []).append(rows[-1].get("Kp"))
        reports[rel], pages[rel] = (rep, d), page_rel(rel)
    rows.append({"status": "failed", "input": "sample_logs/bad.csv", "loop": "ex3_fopdt",
                 "error": "sample_logs/bad.csv: no column TIC101.OP"})  # fmt: skip
    trends = {loop: trend_svg(v, f"Kp of loop {loop}") for loop, v in kp.items()}
    (out / "index.html").write_text(index_html(rows, reports, pages, trends))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--figures", nargs="*", default=[], metavar="NAME")
    ap.add_argument("--batch", type=Path, metavar="DIR")
    args = ap.parse_args(argv)
    os.environ.setdefault("SOURCE_DATE_EPOCH", "0")
    os.chdir(ROOT)  # the reports name their recordings from the repository root
    args.out.mkdir(parents=True, exist_ok=True)
    for path in _reports():
        name = path.name[: -len(".json")]
        _report_files(args.out, path, "all" in args.figures or name in args.figures)
    _index(args.out)
    helps = [_cli(["--help"])] + [_cli([c, "--help"]) for c in SUBCOMMANDS]
    (args.out / "help.txt").write_text("\n".join(helps))
    if args.batch is not None:
        from relayid.html import write_batch_html

        dst = args.out / "batch"
        shutil.copytree(args.batch, dst)
        loops = ROOT / "sample_logs" / "loops.toml"
        res = write_batch_html(dst, config=loops, force=True, figures=True)
        (args.out / "batch.json").write_text(
            json.dumps({"pages": len(res.pages), "errors": res.errors}, indent=1)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
