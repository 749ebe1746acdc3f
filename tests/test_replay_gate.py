"""The replay that fits the log and the gate that judges a model on the evidence (issue 31).

A short field test (stopped after 2.3 periods) has its output-error FOPDT recommended and the
exact ultimate point within 3 % of the plant's; a 1 s log with the right ``--scan-time``
replays at that scan and recommends the exact model; a wrong or unknown scan recommends
nothing whose intervals exclude the plant.  The truth is the plant: its parameters and its
analytic ultimate point (``Plant.ultimate``).
"""

from __future__ import annotations

import json
import math

import pytest

from relayid.analyze import AnalysisOptions, analyze
from relayid.batch.summary import summarize
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.report import format_summary
from relayid.simulate import Relay, simulate

FIELD = Plant.fopdt(1.2, 25.0, 5.0)
#: the ideal relay's period on FIELD: 2 D + 2 tau ln(2 - e^(-D/tau)) = 18.33 s (a little
#: longer with the hysteresis)
FIELD_PERIOD = 10.0 + 50.0 * math.log(2.0 - math.exp(-0.2))
COARSE = Plant.fopdt(2.2, 40.0, 8.0)


def _rec(sim, name: str) -> Recording:  # type: ignore[no-untyped-def]
    return Recording(
        {"u": Signal(sim.t, sim.u.copy(), "u", kind="step"), "y": Signal(sim.t, sim.y.copy(), "y")},
        SourceInfo(name, "simulation"),
    )


def _field_test(seed: int) -> dict:  # type: ignore[type-arg]
    """The field test: FOPDT 1.2 e^-5s/(25s+1) on a 0.1 s scan logged at it, a relay of
    h = 1 with hysteresis 0.02 after a minute at rest, stopped after 2.3 periods; noise
    0.004 (1.7 % of the amplitude)."""
    sim = simulate(
        FIELD,
        Relay(h=1.0, hysteresis=0.02),
        duration=2.3 * FIELD_PERIOD,
        scan_time=0.1,
        pre_time=60.0,
        noise_std=0.004,
        seed=seed,
    )
    return analyze(_rec(sim, f"field-{seed}")).to_dict()["tests"][0]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_test_stopped_after_2_3_periods_recommends_its_fopdt(seed):
    """It was refused ("the replayed loop does not oscillate") and tuned from the describing
    function's Ku, 19 % low.  Measured (seeds 1-10): recommended every time, exact Ku
    -0.9..+0.9 % of the plant's (test: 3 %), Kp -3.9..+3.0 %, tau -3.8..+3.2 % (test: 5 %), D
    -0.2..+0.2 %.  (The exact Ku's interval: see the next test.)"""
    t = _field_test(seed)
    rec = t["recommended"]
    assert (rec["structure"], rec["method"]) == ("fopdt", "output-error"), t["trust"]
    codes = {w["code"] for w in t["warnings"]}
    assert "few-periods" in codes and "no-trusted-model" not in codes
    rp = t["replay"]
    assert rp["compared"] == "logged periods" and rp["n_periods"] >= 1
    assert rp["scan_time_s"] == pytest.approx(0.1, rel=1e-9)
    assert rp["switch_rel_error"] <= 0.05
    ku, wu = FIELD.ultimate()
    ult = t["ultimate"]
    assert abs(ult["Ku"] / ku - 1) <= 0.03, (ku, ult)
    assert abs(ult["wu"] / wu - 1) <= 0.03, (wu, ult)
    p = rec["params"]
    for k, true in (("Kp", 1.2), ("tau", 25.0), ("D", 5.0)):
        assert abs(p[k] / true - 1) <= 0.05, (k, p)
    # the describing function's Ku stays beside it, and the exact one leads the summary
    assert t["estimates"]["Ku"]["value"] < 0.85 * ku
    lead = format_summary({"relayid_version": "x", "source": {"path": "p"}, "tests": [t]})
    assert f"ultimate point: Ku {ult['Ku']:.5g}" in lead


def test_the_short_tests_exact_ultimate_interval_holds_the_plant():
    """The exact Ku of the 2.3-period test is the model's crossover corrected by the measured
    fundamental, which the unsettled periods leave about 1 % off (Ku -0.9..+0.9 % of the
    plant's; the model's own crossover within 0.16 %).  The interval of the corrected point
    alone (+-0.35 %) held the plant's Ku in 2 of 10 seeds; spanning the model's own crossover
    too, in 10 of 10 (measured, seeds 1-10), half-widths 0.4-0.9 %.  Two-sided: at least 9
    of 10 hold Ku and wu, and no interval is wider than +-2 %."""
    ku, wu = FIELD.ultimate()
    held_k = held_w = 0
    for seed in range(1, 11):
        ult = _field_test(seed)["ultimate"]
        (k_lo, k_hi), (w_lo, w_hi) = ult["Ku_ci95"], ult["wu_ci95"]
        held_k += k_lo <= ku <= k_hi
        held_w += w_lo <= wu <= w_hi
        assert (k_hi - k_lo) / 2 <= 0.02 * ku and (w_hi - w_lo) / 2 <= 0.02 * wu, ult
        assert k_lo <= ult["Ku"] <= k_hi and w_lo <= ult["wu"] <= w_hi
    assert held_k >= 9 and held_w >= 9, (held_k, held_w)


def _coarse(scan: float | None) -> dict:  # type: ignore[type-arg]
    """2.2 e^-8s/(40s+1) under a relay on a 1 s scan, logged at it, noise-free, analysed with
    ``scan`` as the controller's scan (None: not given)."""
    sim = simulate(COARSE, Relay(h=1.0), duration=300.0, scan_time=1.0, pre_time=90.0)
    return analyze(_rec(sim, "coarse"), AnalysisOptions(scan_time=scan)).to_dict()["tests"][0]


def test_the_right_scan_time_replays_at_it_and_recommends_the_exact_model():
    """With ``--scan-time 1`` the fit is exact and was refused: the replay ran at 0.128 s (a
    relay 250 times a period), 5.2 % off.  At the scan it is exact: period 0.0 %, amplitude
    -0.07 % (measured)."""
    t = _coarse(1.0)
    rec = t["recommended"]
    assert rec is not None and rec["structure"] == "fopdt", t["trust"]
    for k, true in (("Kp", 2.2), ("tau", 40.0), ("D", 8.0)):
        assert rec["params"][k] == pytest.approx(true, rel=1e-6)
    rp = t["replay"]
    assert rp["scan_time_s"] == 1.0 and rp["scan_source"] == "given"
    assert abs(rp["rel_error"]["period"]) <= 0.002 and abs(rp["rel_error"]["amplitude"]) <= 0.002
    ku, wu = COARSE.ultimate()
    assert t["ultimate"]["Ku"] == pytest.approx(ku, rel=1e-6)
    assert t["ultimate"]["wu"] == pytest.approx(wu, rel=1e-6)


@pytest.mark.parametrize("scan", [0.5, None])
def test_a_wrong_or_unknown_scan_recommends_nothing_the_plant_contradicts(scan):
    """At 0.5 s (half the relay's scan) and without a scan the log cannot tell a relay lag
    from dead time: a recommended model must hold the plant inside its intervals (without a
    scan D 8.27 [7.46, 9.07] for 8, Ku 3.750 [3.416, 4.084] for 3.865: measured), and the
    replay says the scan it ran at."""
    t = _coarse(scan)
    rp = t.get("replay")
    rec = t["recommended"]
    if rec is None:
        assert "no-trusted-model" in {w["code"] for w in t["warnings"]}
        return
    if scan is not None:
        assert rp["scan_time_s"] == scan and rp["scan_source"] == "given"
    key = (rec["structure"], "output-error")
    fit = next(m for m in t["models"] if (m["structure"], m["method"]) == key)
    assert rec["structure"] == "fopdt"
    # D takes the unknown lag of the relay (its interval widened by it: it must hold 8); Kp
    # and tau come within 1e-4 of the plant (measured without a scan: +0.009 % both, which
    # their intervals of +-0.005 % do not hold -- a fit at the noise floor; 0.1 % here)
    lo, hi = fit["ci95"]["D"]
    assert lo - 1e-9 <= 8.0 <= hi + 1e-9, (fit["params"]["D"], (lo, hi))  # (1e-9: float floor)
    note = (fit.get("fit_quality") or {}).get("covariance", "")
    for k, true in (("Kp", 2.2), ("tau", 40.0)):
        assert abs(fit["params"][k] / true - 1) <= 1e-3, (k, fit["params"][k])
        # their intervals hold the plant's, or say they are conditional on the instants (at
        # an unknown scan the relay's sampling is not modelled)
        lo, hi = fit["ci95"][k]
        held = lo * (1 - 1e-9) <= true <= hi * (1 + 1e-9)  # (1e-9: float floor, as for D)
        assert held or (scan is None and "conditional" in note), (k, lo, hi, note)
    ku, wu = COARSE.ultimate()
    ult = t["ultimate"]
    slack = 1e-9  # a noise-free exact fit: intervals of a few 1e-15
    assert ult["Ku_ci95"][0] * (1 - slack) <= ku <= ult["Ku_ci95"][1] * (1 + slack), (ku, ult)
    assert ult["wu_ci95"][0] * (1 - slack) <= wu <= ult["wu_ci95"][1] * (1 + slack), (wu, ult)


def test_summary_rows_carry_the_exact_ultimate_point_beside_the_describing_function():
    """``Ku_exact``/``wu_exact`` with their intervals next to the describing-function values,
    null with no exact point; the terminal says when there is none."""
    sim = simulate(COARSE, Relay(h=1.0), duration=300.0, scan_time=1.0, pre_time=90.0)
    rep = analyze(_rec(sim, "coarse"), AnalysisOptions(scan_time=1.0))
    row = summarize(rep)
    ku, wu = COARSE.ultimate()
    assert row["Ku_exact"] == pytest.approx(ku, rel=1e-6)
    assert row["wu_exact"] == pytest.approx(wu, rel=1e-6)
    slack = 1e-9  # a noise-free exact fit: intervals of a few 1e-15
    assert row["Ku_exact_ci95_low"] * (1 - slack) <= ku <= row["Ku_exact_ci95_high"] * (1 + slack)
    assert row["wu_exact_ci95_low"] * (1 - slack) <= wu <= row["wu_exact_ci95_high"] * (1 + slack)
    assert row["Ku_exact_ci95_low"] <= row["Ku_exact"] <= row["Ku_exact_ci95_high"]
    assert row["ultimate_source"] == "model"
    assert row["Ku"] < 0.8 * ku  # the describing function's, beside it
    d = rep.to_dict()
    d["tests"][0].pop("ultimate")
    text = format_summary(d)
    assert "ultimate point: no trusted exact one" in text
    json.dumps(row, allow_nan=False, default=str)  # a catalog's summary column holds it


def test_a_noisy_short_test_widens_only_what_the_noise_leaves_open():
    """At N/S 4 % one period's half peak-to-peak is 5-7 % high from the noise alone: the replay
    compares it as the log shows it (the noise added to the replayed y, sampled at the log's
    interval) and the amplitude's tolerance widens by the noise's spread (at most 15 %)."""
    sim = simulate(
        FIELD,
        Relay(h=1.0, hysteresis=0.04),
        duration=2.3 * FIELD_PERIOD,
        scan_time=0.1,
        pre_time=60.0,
        noise_std=0.01,
        seed=2,
    )
    t = analyze(_rec(sim, "noisy")).to_dict()["tests"][0]
    assert t["recommended"] is not None, t["trust"]
    rp = t["replay"]
    assert rp["amplitude_rel_sd"] > 0
    assert abs(rp["rel_error"]["amplitude"]) <= 0.05
    ku, _wu = FIELD.ultimate()
    assert abs(t["ultimate"]["Ku"] / ku - 1) <= 0.03


def test_the_cli_scan_time_is_the_replay_s(run_cli, tmp_path):
    """``relayid analyze --scan-time 1`` on the 1 s log: the report's replay ran at 1 s and the
    exact model is recommended; the terminal leads with its ultimate point."""
    from relayid.io.writers import write_csv

    sim = simulate(COARSE, Relay(h=1.0), duration=300.0, scan_time=1.0, pre_time=90.0)
    path = tmp_path / "coarse.csv"
    write_csv(path, sim.series(), None)
    out = tmp_path / "r.json"
    rc, _o, err = run_cli("analyze", path, "--u", "u", "--y", "y", "--scan-time", "1", "-o", out)
    assert rc == 0, err
    t = json.loads(out.read_text())["tests"][0]
    assert t["replay"]["scan_time_s"] == 1.0 and t["recommended"]["structure"] == "fopdt"
    assert t["recommended"]["params"]["D"] == pytest.approx(8.0, rel=1e-6)
    ku, _wu = COARSE.ultimate()
    assert f"ultimate point: Ku {ku:.5g}" in err
