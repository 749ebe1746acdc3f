"""Make the README's screenshot of the post-mortem page, docs/postmortem_page.png: the page
``relayid analyze sample_logs/ex3_fopdt.csv --html PAGE.html`` writes (the paper's Example 3,
``e^{-2s}/(10s+1)``), rendered headless in Debian's chromium through Playwright (the PyPI
wheel; no browser download: ``apt-get install chromium``), the top of the page at 1000 px
wide.  The page itself goes to a temporary folder; the PNG is reduced to a 256-colour palette
(Pillow, which matplotlib requires) to stay small.

Usage:  python scripts/screenshot_page.py [OUT.png] [--height PX]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import relayid.testing as relayid_testing

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM, ARGS = relayid_testing.CHROMIUM, relayid_testing.CHROMIUM_ARGS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(ROOT / "docs" / "postmortem_page.png"))
    ap.add_argument("--width", type=int, default=1000)
    ap.add_argument("--height", type=int, default=1250, help="the part of the page shown")
    args = ap.parse_args(argv)
    from PIL import Image
    from playwright.sync_api import sync_playwright

    from relayid.analyze import analyze_file
    from relayid.html import write_page
    from relayid.io import read

    log = "sample_logs/ex3_fopdt.csv"  # relative: the page shows the path as typed
    os.chdir(ROOT)
    sig = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}
    report = analyze_file(log, **sig)
    out = Path(args.out).resolve()
    with tempfile.TemporaryDirectory() as tmp:
        page_path = Path(tmp) / "ex3_fopdt.html"
        write_page(report, page_path, recording=read(log, **sig))
        size_kb = page_path.stat().st_size / 1024
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": args.width, "height": args.height})
            page.goto(page_path.as_uri(), wait_until="load")
            shot = Path(tmp) / "shot.png"
            page.screenshot(path=str(shot))  # the viewport: the top of the page
            browser.close()
        img = Image.open(shot).convert("RGB")
        img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
    print(
        f"wrote {out} ({out.stat().st_size // 1024} KB, {img.size[0]}x{img.size[1]}) "
        f"of a {size_kb:.0f} KB page"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
