"""Make the README's figure, docs/figure_ex4.png: the post-mortem figure of the paper's
Example 4 (sample_logs/ex4_sopdt.csv, ``e^{-2s}/((10s+1)(s+1))``, true Kp = 1), as
``relayid analyze sample_logs/ex4_sopdt.csv --plot`` draws it, plus the true values of the
plant in the convergence panel.  The PNG is reduced to a 256-colour palette (Pillow, which
matplotlib requires) to stay small.

Usage:  python scripts/make_readme_figure.py [OUT.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(out: str | None = None) -> int:
    from PIL import Image

    from relayid.analyze import analyze_file
    from relayid.io import read
    from relayid.plant import Plant
    from relayid.plot import plot_report

    log = "sample_logs/ex4_sopdt.csv"  # relative: the title shows the path as typed
    target = Path(out) if out else ROOT / "docs" / "figure_ex4.png"
    plant = Plant.sopdt(1.0, 10.0, 1.0, 2.0)
    Ku, wu = plant.ultimate()
    import os

    os.chdir(ROOT)
    report = analyze_file(log).to_dict()
    [path] = plot_report(
        report, read(log), target, true_values={"Kp": plant.dc_gain, "Ku": Ku, "wu": wu}
    )
    img = Image.open(path).convert("RGB")
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    print(f"wrote {path} ({Path(path).stat().st_size // 1024} KB, {img.size[0]}x{img.size[1]})")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
