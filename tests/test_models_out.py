"""Issue 17, models out: ``report.models()`` as objects, their exact frequency response, and
python-control models whose Nyquist point at the report's ``wu`` is the report's exact
ultimate point (phase -180 deg, gain 1/Ku) to what the Padé order of the dead time allows."""

from __future__ import annotations

import datetime as dt
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, rel_err

import relayid
from relayid.errors import ConfigError, FitError
from relayid.models import Model, pade_phase_error
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

EPOCH = dt.datetime(2026, 3, 5, 8, 0, tzinfo=dt.timezone.utc)
#: docs/python.md: the Nyquist point at `wu` has gain `1/Ku` "within 1e-9"; `freqresp` and the
#: exact-delay response give `-1/Ku` "within 1e-9"
NYQUIST_TOL = 1e-9
PLANTS = {
    "fopdt": Plant.fopdt(1.0, 10.0, 2.0),
    "sopdt": Plant.sopdt(2.0, 8.0, 3.0, 1.5),
}


def _report(which: str):
    plant = PLANTS[which]
    sim = simulate(
        plant,
        Relay(1.0, 0.05),
        duration=150,
        scan_time=0.01,
        u0=50.0,
        y0=20.0,
        pre_time=30.0,
        post_time=10.0,
    )
    if which == "fopdt":  # through a wide DataFrame
        idx = pd.date_range(EPOCH, periods=sim.t.size, freq="10ms")
        df = pd.DataFrame({"OP [%]": sim.u, "PV [degC]": sim.y}, index=idx)
        return relayid.analyze_frame(df, u="OP", y="PV")
    return relayid.analyze_arrays(sim.t, sim.u, sim.y)


@pytest.fixture(scope="module", params=sorted(PLANTS))
def case(request):
    return request.param, PLANTS[request.param], _report(request.param)


def test_models_are_the_reports_entries(case):
    _name, _plant, rep = case
    t = rep.tests[0]
    models = rep.models()
    assert len(models) == len(t["models"]) == len(rep.test(0).models())
    for m, d in zip(models, t["models"], strict=True):
        assert isinstance(m, Model)
        assert (m.structure, m.method) == (d["structure"], d["method"])
        assert dict(m.params) == d["params"] and dict(m.units) == d["units"]
        assert (dict(m.stderr) if m.stderr is not None else None) == d.get("stderr")
        assert (m.test, m.phase) == (t["test"], t["phase"])
    best = [m for m in models if m.recommended]
    assert len(best) == 1 and rep.recommended_model() == best[0]
    assert (best[0].structure, best[0].method) == (
        t["recommended"]["structure"],
        t["recommended"]["method"],
    )
    assert str(best[0]).startswith(f"{best[0].structure} ({best[0].method}, recommended): ")


def test_freqresp_is_the_exact_ultimate_point(case):
    name, plant, rep = case
    ult = rep.tests[0]["ultimate"]
    assert ult["method"].startswith("phase crossover of the recommended model")
    m = rep.recommended_model()
    assert m is not None and m.structure == name
    g = complex(m.freqresp(ult["wu"]))
    # the report's point is this model's phase crossover, found to brentq's 1e-13
    assert abs(g - (-1.0 / ult["Ku"])) <= NYQUIST_TOL / ult["Ku"]
    ku, wu = m.ultimate()
    assert rel_err(ku, ult["Ku"]) < NYQUIST_TOL and rel_err(wu, ult["wu"]) < NYQUIST_TOL
    # and the model is the true plant (noise-free test): its response at a few frequencies
    w = np.array([0.01, 0.1, ult["wu"], 2.0])
    np.testing.assert_allclose(m.freqresp(w), plant.freqresp(w), rtol=1e-5)


@pytest.mark.parametrize("order", [2, 3, 5, 8])
def test_control_transfer_function_at_wu(case, order):
    ctl = pytest.importorskip("control")
    _name, _plant, rep = case
    ult = rep.tests[0]["ultimate"]
    ku, wu = ult["Ku"], ult["wu"]
    m = rep.recommended_model()
    sys_ = m.to_control(pade_order=order)
    assert isinstance(sys_, ctl.TransferFunction)
    poles = len(PLANTS[_name].den) - 1
    assert len(sys_.den[0][0]) - 1 == poles + order  # the Padé factor's order
    g = complex(ctl.frequency_response(sys_, [wu]).complex.ravel()[0])  # the Nyquist point
    x = wu * m.delay
    # Tolerance: the diagonal Padé approximant is all-pass on the imaginary axis, so the gain
    # is exact (float noise) and the error is a phase error; for w D below the order its
    # leading term (n!)^2/((2n)!(2n+1)!) (w D)^(2n+1) bounds it (measured: 0.83-0.94 of it at
    # w D = 1.7).  1e-12: float noise of the polynomials and the report's brentq crossover.
    tol = pade_phase_error(order, x) + 1e-12
    assert abs(abs(g) * ku - 1.0) < NYQUIST_TOL
    assert abs(g * ku + 1.0) <= tol
    phase = np.angle(g)  # -180 deg = +-pi
    assert abs(abs(phase) - np.pi) <= tol
    if order <= 3:  # the Padé error, not float noise, is what the tolerance allows here
        assert abs(g * ku + 1.0) > 0.5 * pade_phase_error(order, x)


def test_control_exact_delay_frequency_response(case):
    ctl = pytest.importorskip("control")
    _name, _plant, rep = case
    ult = rep.tests[0]["ultimate"]
    m = rep.recommended_model()
    w = np.array([0.1 * ult["wu"], ult["wu"], 3.0 * ult["wu"]])
    frd = m.to_control(exact_delay=True, omega=w)
    assert isinstance(frd, ctl.FrequencyResponseData)
    resp = frd.frdata[0, 0, :]
    np.testing.assert_array_equal(resp, m.freqresp(w))
    assert abs(resp[1] * ult["Ku"] + 1.0) < NYQUIST_TOL  # exactly -1/Ku: no approximation
    default = m.to_control(exact_delay=True)
    assert len(default.omega) == 500


def test_model_errors():
    pytest.importorskip("control")
    m = Model("fopdt", "atv", {"Kp": 1.0, "tau": 10.0, "D": 2.0})
    with pytest.raises(ConfigError, match="pade_order must be a whole number >= 1"):
        m.to_control(pade_order=0)
    no_d = Model("fopdt", "atv", {"Kp": 1.0, "tau": 10.0, "D": 0.0})
    assert len(no_d.to_control(pade_order=0).den[0][0]) == 2  # no dead time: no Padé
    bad = Model("sopdt", "atv", {"Kp": 1.0, "tau1": None, "tau2": 1.0, "D": 2.0})
    with pytest.raises(FitError, match="no finite tau1"):
        bad.freqresp(1.0)
    with pytest.raises(FitError, match="unknown model structure 'pid'"):
        Model("pid", "x", {}).plant()


def test_models_of_a_report_file():
    """The models of a report written to JSON and read back are the same objects."""
    from relayid.report import Report

    rep = relayid.analyze_file(REPO / "sample_logs" / "ex4_sopdt.csv", u="TIC101.OP", y="TIC101.PV")
    d = json.loads(rep.to_json())
    back = Report(d["source"], d["tests"], (), d["processing"], d["tests_found"])
    assert back.models() == rep.models()


def test_models_and_frames_import_no_heavy_module():
    """``import relayid`` and a model's frequency response need neither pandas nor control."""
    code = (
        "import relayid, sys\n"
        "m = relayid.Model('fopdt', 'atv', {'Kp': 1.0, 'tau': 10.0, 'D': 2.0})\n"
        "m.freqresp([0.1, 1.0])\n"
        "print(sorted(k for k in ('pandas', 'control', 'pyarrow', 'scipy') if k in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO
    )
    assert out.stdout.strip() == "[]"


def test_the_readme_example_runs(monkeypatch):
    """README, "From Python": the DataFrame -> report -> frames -> python-control example."""
    pytest.importorskip("control")
    text = (REPO / "README.md").read_text()
    marker = "<!-- the example below is run by tests/test_models_out.py -->\n```python\n"
    code = text[text.index(marker) + len(marker) :].split("```", 1)[0]
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(REPO)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    rep = ns["report"]
    ult = rep.tests[0]["ultimate"]
    assert list(ns["est"]["estimate"][:2]) == ["Kp", "Kp_df"]
    assert ns["model"].structure == "fopdt" and len(ns["models"]) and len(ns["tuning"])
    g = complex(ns["G"](1j * ult["wu"]))
    assert abs(g * ult["Ku"] + 1.0) < pade_phase_error(5, ult["wu"] * ns["model"].delay) + 1e-12
    assert pade_phase_error(5, ult["wu"] * ns["model"].delay) < 3.5e-8  # the README's "3e-8"
