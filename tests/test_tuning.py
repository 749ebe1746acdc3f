"""Tuning rules and the robustness they give, against published values and brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relayid.plant import Plant
from relayid.tuning import Controller, margins, model_rules, tuning_table, ultimate_rules


def simc_pi(plant_params):
    return next(c for r, c, _ in model_rules("fopdt", plant_params) if r == "SIMC")


def test_simc_pi_on_a_fopdt_gives_skogestads_margins():
    # Skogestad (2003), tau_c = theta, tau1 <= 8 theta (Ti = tau1): GM 3.14, PM 61.4 deg, Ms 1.59
    p = {"Kp": 1.0, "tau": 10.0, "D": 2.0}
    c = simc_pi(p)
    assert c.Kc == pytest.approx(2.5) and c.Ti == pytest.approx(10.0)
    m = margins(Plant.fopdt(1.0, 10.0, 2.0), c)
    # Skogestad's printed digits: half a unit of the last one (3.1416, 61.352, 1.5905 measured)
    assert m.gain_margin == pytest.approx(3.14, abs=0.005)
    assert m.phase_margin_deg == pytest.approx(61.4, abs=0.05)
    assert m.Ms == pytest.approx(1.59, abs=0.005)
    assert m.stable


def test_simc_pi_on_an_integrating_process_gives_skogestads_margins():
    # Skogestad (2003), integrating process, tau_c = theta, Ti = 8 theta: GM 2.96, PM 46.9, Ms 1.70
    plant = Plant((1.0,), (1.0, 0.0), 2.0, 0.1)
    c = next(c for r, c, _ in model_rules("ipdt", {"Kv": 0.1, "D": 2.0}) if r == "SIMC")
    m = margins(plant, c)
    # Skogestad's printed digits: half a unit of the last one (2.9634, 46.864, 1.7035 measured)
    assert m.gain_margin == pytest.approx(2.96, abs=0.005)
    assert m.phase_margin_deg == pytest.approx(46.9, abs=0.05)
    assert m.Ms == pytest.approx(1.70, abs=0.005)


@pytest.mark.parametrize("plant", [Plant.fopdt(2.0, 10.0, 2.0), Plant.sopdt(1.0, 8.0, 2.0, 1.0)])
def test_margins_agree_with_the_loop_itself(plant):
    c = Controller(1.5, 9.0, 1.0)
    m = margins(plant, c)
    L = lambda w: complex(plant.freqresp(w) * c.freqresp(w))  # noqa: E731
    # at the phase crossover, GM * L = -1 (the loop with the gain raised by GM is marginal)
    # no claim: the crossovers' root tolerance (1e-16 measured); margin: float noise
    assert abs(m.gain_margin * L(m.w180) + 1) < 1e-8
    assert abs(abs(L(m.wc)) - 1) < 1e-9
    ang = math.degrees(math.atan2(L(m.wc).imag, L(m.wc).real))
    assert m.phase_margin_deg == pytest.approx(180 + ang if ang < 0 else ang - 180, abs=1e-6)
    w = np.geomspace(1e-3, 1e2, 400_000)
    S = 1 / np.abs(1 + plant.freqresp(w) * c.freqresp(w))
    # the 400,000-point grid's resolution (2.2e-10 measured); margin: float noise
    assert m.Ms == pytest.approx(S.max(), rel=1e-6) and m.Ms >= S.max()


def test_a_too_aggressive_controller_is_unstable():
    m = margins(Plant.fopdt(1.0, 10.0, 2.0), Controller(20.0, 2.0))
    assert not m.stable and m.gain_margin < 1


def test_ultimate_rules_from_the_true_ultimate_point():
    plant = Plant.fopdt(1.0, 10.0, 2.0)
    Ku, wu = plant.ultimate()
    Pu = 2 * math.pi / wu
    rows = {(r, c.kind): c for r, c, _ in ultimate_rules(Ku, Pu)}
    zn = rows[("Ziegler-Nichols", "PID")]
    assert (zn.Kc, zn.Ti, zn.Td) == pytest.approx((0.6 * Ku, Pu / 2, Pu / 8))
    tl = rows[("Tyreus-Luyben", "PI")]
    assert (tl.Kc, tl.Ti) == pytest.approx((Ku / 3.2, 2.2 * Pu))
    # Tyreus-Luyben is the more conservative of the two
    assert (
        margins(plant, tl).gain_margin > margins(plant, rows[("Ziegler-Nichols", "PI")]).gain_margin
    )


def test_tuning_table_covers_the_rules_and_negative_gains():
    plant = Plant.sopdt(-2.0, 10.0, 1.0, 2.0)
    Ku, wu = Plant.sopdt(2.0, 10.0, 1.0, 2.0).ultimate()
    rows = tuning_table(
        plant,
        "sopdt",
        {"Kp": -2.0, "tau1": 10.0, "tau2": 1.0, "D": 2.0},
        Ku=Ku,
        Pu=2 * math.pi / wu,
    )
    assert {r.rule for r in rows} == {
        "SIMC",
        "AMIGO",
        "lambda",
        "Ziegler-Nichols",
        "Tyreus-Luyben",
    }
    assert all(r.Kc < 0 for r in rows)  # a negative-gain plant needs a direct-acting controller
    for r in rows:
        if r.rule in ("SIMC", "AMIGO", "lambda"):
            assert r.stable and r.Ms is not None and 1.0 < r.Ms < 2.0, r
    amigo = [r for r in rows if r.rule == "AMIGO"]
    assert all(r.Ms is not None and r.Ms < 1.6 for r in amigo)  # AMIGO aims at Ms = 1.4


def test_errors():
    with pytest.raises(ValueError, match="need finite Kc, Ti > 0"):
        Controller(math.nan, 1.0)
    with pytest.raises(ValueError, match="non-zero gain and at least one pole"):
        margins(Plant((1.0,), (1.0,), 1.0, 1.0), Controller(1.0, 1.0))
    with pytest.raises(ValueError, match="Ku and Pu must be finite and > 0"):
        ultimate_rules(-1.0, 5.0)
    with pytest.raises(ValueError, match="unknown model structure 'x'"):
        model_rules("x", {})
    with pytest.raises(ValueError, match="needs a lag and a dead time"):
        model_rules("fopdt", {"Kp": 1.0, "tau": 5.0, "D": 0.0})
    with pytest.raises(ValueError, match="needs a dead time"):
        model_rules("ipdt", {"Kv": 1.0, "D": 0.0})
