"""Issue 17: ``docs/postmortem.ipynb`` runs, from a DataFrame (a simulated relay test stored as a
historian keeps it) to the report's frames, a python-control model and the post-mortem page.

It is stored without outputs, and executed with nbclient in the test's tmp folder (it writes
``postmortem.html`` and ``postmortem.json`` there, nothing into the repository); skipped with
the reason where nbclient, nbformat or ipykernel is missing."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from helpers import REPO

from relayid.models import pade_phase_error
from relayid.plant import Plant

NOTEBOOK = REPO / "docs" / "postmortem.ipynb"


def _need(name: str):  # type: ignore[no-untyped-def]
    return pytest.importorskip(name, reason=f"{name} is not installed (the test extra has it)")


def test_the_notebook_is_stored_without_outputs():
    nbformat = _need("nbformat")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.outputs == [] and c.execution_count is None for c in code)


def test_the_notebook_runs_to_the_page(tmp_path: Path):
    nbformat = _need("nbformat")
    nbclient = _need("nbclient")
    _need("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    before = sorted(p.name for p in NOTEBOOK.parent.iterdir())
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert errors == []
    # the first cell shows five rows of the frame (it showed an empty iloc[1500:1505] of a
    # frame of 1,400 rows: issue 34)
    first = next(c for c in nb.cells if c.cell_type == "code")
    shown = "".join(o.get("data", {}).get("text/plain", "") for c in [first] for o in c.outputs)
    rows = [ln for ln in shown.splitlines() if ln.startswith("2026-03-05")]
    assert len(rows) == 5, shown
    assert sorted(p.name for p in tmp_path.iterdir()) == ["postmortem.html", "postmortem.json"]
    assert sorted(p.name for p in NOTEBOOK.parent.iterdir()) == before  # nothing in docs/
    rep = json.loads((tmp_path / "postmortem.json").read_text(encoding="utf-8"))
    page = (tmp_path / "postmortem.html").read_text(encoding="utf-8")
    ult = rep["tests"][0]["ultimate"]
    # the page prints the report's exact Ku (5 significant digits) ...
    shown = re.escape(f"{ult['Ku']:.5g}")
    assert re.search(rf'data-key="Ku">{shown}<', page)
    assert "<svg" in page  # with the figure (matplotlib is a test extra)
    # ... and the report's 95 % interval holds the true Ku and wu of the plant the notebook
    # simulates (a log of every 5th scan at 5 digits: the interval is the claim it makes)
    ku, wu = Plant.fopdt(1.0, 10.0, 2.0).ultimate()
    assert ult["Ku_ci95"][0] <= ku <= ult["Ku_ci95"][1]
    assert ult["wu_ci95"][0] <= wu <= ult["wu_ci95"][1]
    # the python-control model's Nyquist point at wu is -1/Ku (printed by the notebook):
    # docs/python.md, the gain exact and the phase within the Pade order's error (here order 5
    # at wu D ~ 1.7: 3e-8 rad), plus 1e-9 for the report's ultimate point
    out = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    if "python-control is not installed" not in out:
        m = re.search(r"\|G\(j wu\) \+ 1/Ku\| = ([-+0-9.e]+)", out)
        assert m, out[-500:]
        d = rep["tests"][0]["recommended"]["params"]["D"]
        bound = (pade_phase_error(5, ult["wu"] * d) + 1e-9) / ult["Ku"]
        assert float(m.group(1)) <= bound, (m.group(1), bound)
