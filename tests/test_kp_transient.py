"""Issue 33's finding: a noise-free output-biased phase on a SOPDT gave ``Kp`` 0.99967
[0.99946, 0.99989], excluding the true 1.  The windows of the area ratio run crossing to
crossing of one level of ``y``, which fixes all of a first-order lag's state but not the
slope of a second-order one: while the oscillation still settles, the sum of the windows
keeps ``-tau1 tau2 (m_last - m_first)``, and fitting ``Kp`` takes up a transient that decays
the same way in every window, so the residuals did not show it.  ``estimate.transient.
transient_terms`` regresses the windows' areas on their input areas and changes of slope
and takes that part out (and its error into the interval).  Here against the truth, both
ways: the point, and the interval holding the true gain without being wide."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import recording_of

from relayid.analyze import analyze
from relayid.estimate.transient import transient_terms
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

#: docs/method.md: after the transient's part is taken out, a noise-free output-biased phase
#: gives `Kp` "within 1e-6" of the true gain at scans of 10-50 ms (at most 2.7e-7 measured:
#: the FOPDT at 50 ms; before: 9.7e-4 on the SOPDT at 50 ms), its interval "within 2e-7"
#: of it (the truth outside by at most 8.9e-8 measured, the FOPDT at 50 ms; before: 2.3e-4)
KP_TRANSIENT_TOL = 1e-6
CI_TRANSIENT_TOL = 2e-7
#: too wide fails too: every half-width measured under 1.3e-6 (the SOPDT 5/1/1 at 30 ms)
CI_WIDTH_MAX = 1e-5

CASES = [
    ("sopdt_10_4_2", Plant.sopdt(1.0, 10.0, 4.0, 2.0), scan)
    for scan in (0.01, 0.02, 0.03, 0.04, 0.05)
] + [
    ("sopdt_5_1_1", Plant.sopdt(1.0, 5.0, 1.0, 1.0), 0.01),
    ("sopdt_5_1_1", Plant.sopdt(1.0, 5.0, 1.0, 1.0), 0.03),
    ("fopdt_10_2", Plant.fopdt(1.0, 10.0, 2.0), 0.01),
    ("fopdt_10_2", Plant.fopdt(1.0, 10.0, 2.0), 0.05),
]


@pytest.mark.parametrize(("name", "plant", "scan"), CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_a_noise_free_output_biased_phase_gives_the_true_gain_inside_its_interval(
    name, plant, scan
):
    sim = simulate(plant, Relay(1.0, delta_o=0.5), duration=150, scan_time=scan, pre_time=30)
    (test,) = analyze(recording_of(sim)).to_dict()["tests"]
    assert test["relay"]["kind"] == "output-biased"
    kp = test["estimates"]["Kp"]
    truth = plant.dc_gain
    assert abs(kp["value"] / truth - 1) < KP_TRANSIENT_TOL, kp
    lo, hi = (x / truth for x in kp["ci95"])
    assert lo - CI_TRANSIENT_TOL <= 1.0 <= hi + CI_TRANSIENT_TOL, kp
    assert 0 < hi - lo < 2 * CI_WIDTH_MAX, kp


def test_the_transient_part_is_the_slope_term_where_one_is_there():
    """Windows whose areas carry ``c dm`` exactly: the part comes back as ``c dm``; its error
    is that of ``c``'s estimate (0: exact data) times ``dm``."""
    iu = np.array([2.0, 2.1, 1.9, 2.0, 2.05, 1.95])
    dm = -1e-3 * 0.2 ** np.arange(6)
    part, se = transient_terms(1.5 * iu - 40.0 * dm, iu, dm)
    np.testing.assert_allclose(part, -40.0 * dm, rtol=1e-9)
    assert np.all(np.abs(se) < 1e-12 * np.abs(dm))


def test_no_transient_part_is_taken_from_noise():
    """Areas that are ``Kp`` times the input areas plus noise, slopes unrelated to them: the
    slope term is not significant at 1e-3 in any of 200 seeded draws (none taken out)."""
    rng = np.random.default_rng(33)
    taken = 0
    for _ in range(200):
        iu = 2.0 + 0.1 * rng.standard_normal(6)
        dm = 1e-3 * rng.standard_normal(6)
        part, se = transient_terms(1.5 * iu + 1e-2 * rng.standard_normal(6), iu, dm)
        taken += bool(np.any(part != 0) or np.any(se != 0))
    assert taken <= 2  # 0.2 expected at the level 1e-3
    # fewer than four windows: never
    part, se = transient_terms(np.ones(3), np.ones(3), np.array([1.0, -1.0, 2.0]))
    assert not np.any(part) and not np.any(se)


def test_a_transient_is_still_seen_with_the_offset_column_fitted():
    """``period_values`` decides with the window lengths fitted too (an offset per second:
    without it a drift passed for a transient and gave a drifting FOPDT a ``Kp`` of the wrong
    sign, ``tests/test_noise_and_phases.py``'s drift test); a decaying transient is still
    seen then, and its part is the baseline fit's ``c dm``, exact here."""
    rng = np.random.default_rng(7)
    n = 8
    iu = 2.0 + 0.05 * rng.standard_normal(n)
    L = 10.0 + 0.05 * rng.standard_normal(n)
    dm = -1e-3 * 0.3 ** np.arange(n)
    part, se = transient_terms(1.5 * iu - 40.0 * dm, iu, dm, (L,))
    np.testing.assert_allclose(part, -40.0 * dm, rtol=1e-9)
    assert np.all(np.abs(se) < 1e-12 * np.abs(dm))
