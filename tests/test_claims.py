"""The claims table is the tests' own constants (issue 33): docs/claims.md's precision table is
scripts/claims.py's output, every precision phrase of the audited prose has a row, and no test
is looser than the claim it asserts."""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import claims  # noqa: E402


def test_every_precision_phrase_of_the_prose_has_a_row():
    missing = claims.unclaimed()
    assert not missing, "precision claims with no row in scripts/claims.py:\n" + "\n".join(missing)


def test_every_row_quotes_its_page():
    for row in [*claims.CLAIMS, *claims.OTHERS]:
        assert claims.where(row.file, row.quote), f"{row.file}: no longer says {row.quote!r}"


def test_no_test_is_looser_than_its_claim():
    for c in claims.CLAIMS:
        tol = claims.constants(c.test).get(c.constant)
        assert isinstance(tol, float | int), f"{c.test}: no constant {c.constant}"
        assert 0 < tol <= c.bound * (1 + 1e-12), (c.quote, c.constant, tol, c.bound)


def test_each_constant_is_used_by_its_test():
    for c in claims.CLAIMS:
        text = (ROOT / c.test).read_text(encoding="utf-8")
        uses = len(re.findall(rf"\b{c.constant}\b", text))
        assert uses >= 2, f"{c.test}: {c.constant} is defined but never used"


def test_the_table_in_docs_is_the_scripts_output():
    text = (ROOT / "docs" / "claims.md").read_text(encoding="utf-8")
    m = claims.BLOCK.search(text)
    assert m, "docs/claims.md has no <!-- claims:start --> block"
    assert m.group(2) == claims.render(), "rerun: python scripts/claims.py --write"


def test_the_detector_finds_a_new_claim(tmp_path, monkeypatch):
    page = tmp_path / "docs" / "new.md"
    page.parent.mkdir()
    page.write_text("Kp is within 0.3 % of the truth.\nNothing here.\n")
    monkeypatch.setattr(claims, "ROOT", tmp_path)
    monkeypatch.setattr(claims, "SCOPE", ["docs/new.md"])
    assert claims.unclaimed() == [
        "docs/new.md:1: 'within 0.3 %' in 'Kp is within 0.3 % of the truth.'"
    ]
