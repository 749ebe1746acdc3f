"""The headline Kp interval is calibrated on a noisy stored log (issue 31).

The cell of benchmarks/coverage_stored.py that the issue names: FOPDT 1/(10s+1) e^-2s under a
relay of h = 1, input bias 0.05 and hysteresis 3 noise standard deviations, N/S 2 %, a 0.05 s
scan stored every 10th sample (u and y: 15 samples a period, so the switch instants are
reconstructed from y), 20 periods after a 5-period baseline.  Over 200 seeds the 95 % interval
of the area-ratio ``Kp`` (``tests[].estimates.Kp``) must hold the plant's true gain about 95 %
of the time -- two-sided: neither too narrow (it held it in 12 of 20 seeds when the issue was
filed) nor padded (its median half-width below twice the spread of the errors).

Cost: one analysis a seed (the joint fit of the model and the switch instants, then the
analysis held at them: the path the headline takes on a coarse log; no lighter public path
gives the same interval), about 0.4 s CPU each, 80-90 s for the 200 seeds on this machine.
The analyses go through ``relayid.analyze`` on an in-memory recording (the benchmark writes
Parquet; the numbers are the same).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from relayid.analyze import analyze
from relayid.io.archive import store_series
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.simulate import Relay, simulate

PLANT = Plant.fopdt(1.0, 10.0, 2.0)
SEEDS = 200


def _stored_recording(seed: int, noise: float, every: int, bias: float, name: str) -> Recording:
    """One seed of a cell: the FOPDT's noisy relay test stored every ``every``-th scan."""
    Ku, wu = PLANT.ultimate()
    pu = 2 * math.pi / wu
    sigma = noise * 4 / (math.pi * Ku)  # N/S of the describing function's amplitude
    sim = simulate(
        PLANT,
        Relay(h=1.0, delta_i=bias, hysteresis=3 * sigma),
        duration=20 * pu,
        scan_time=0.05,
        u0=50.0,
        y0=20.0,
        pre_time=5 * pu,
        noise_std=sigma,
        seed=seed,
    )
    rule = f"every:{every}"
    st = store_series(sim.t, {"u": (sim.u, rule), "y": (sim.y, rule)})
    return Recording(
        {
            "u": Signal(st["u"][0], st["u"][1], "u", kind="step"),
            "y": Signal(st["y"][0], st["y"][1], "y"),
        },
        SourceInfo(f"{name}-{seed}", "simulation"),
    )


def _headline_kp(
    seed: int, noise: float = 0.02, every: int = 10, bias: float = 0.05
) -> dict | None:  # type: ignore[type-arg]
    """``tests[].estimates.Kp`` of one seed of a cell (None without an interval)."""
    rec = _stored_recording(seed, noise, every, bias, "stored")
    tests = analyze(rec).to_dict()["tests"]
    kp = max(tests, key=lambda t: t["periods"]["count"])["estimates"]["Kp"]
    return kp if kp["ci95"] is not None else None


def test_the_headline_kp_interval_holds_the_true_gain_95_percent_on_a_stored_noisy_log():
    """Measured (2026-12-25, 200 seeds): see docs/benchmarks.md's coverage_stored table, the
    FOPDT every-10th N/S 2 % bias 0.05 row.  A 95 % interval on 200 seeds covers between
    0.90 and 0.99 with probability above 0.998 (binomial): the bounds fail a calibrated
    interval almost never, and one covering 85 % (or padded to 99.5 %) nearly always."""
    kps = [_headline_kp(s) for s in range(1, SEEDS + 1)]
    given = [k for k in kps if k is not None]
    assert len(given) >= 0.95 * SEEDS, f"only {len(given)} of {SEEDS} seeds give an interval"
    held = [k["ci95"][0] <= PLANT.gain <= k["ci95"][1] for k in given]
    coverage = sum(held) / len(held)
    assert 0.90 <= coverage <= 0.99, coverage
    err = np.array([k["value"] - PLANT.gain for k in given])
    spread = 1.4826 * float(np.median(np.abs(err - np.median(err))))
    half = float(np.median([(k["ci95"][1] - k["ci95"][0]) / 2 for k in given]))
    # a calibrated 95 % half-width is 1.96 standard deviations of the errors (their robust
    # spread: a few seeds' net input area is near 0): within a factor 2 of it either way
    assert 0.5 * 1.96 * spread < half < 2 * 1.96 * spread, (half, spread)


def test_the_crossings_common_error_is_the_error_the_joint_fit_alone_misses():
    """FOPDT stored every 5th scan at N/S 5 %, bias 0.25 h (the grid cell whose interval held
    the true gain in 8 of 20 seeds before the crossings' common error was counted): against
    the true gain, the errors are 4.3 times (rms over 20 seeds, 2026-12-25) the standard error
    the joint fit's covariance of the instants gives with its prior as assumed (independent
    crossings), and 1.02 times (30 seeds, with the switching level's error as the common
    part's test-to-test term) the standard error with the crossings' scatter and their error
    common to each direction (``switch_instants.stderr_parts``).  Two-sided: the
    term is needed (the fit alone is off by more than twice) and not padded (rms of the
    standardised errors within 0.7-1.4 on 30 seeds; a calibrated one's spread there is about
    +-0.15)."""
    kps = [_headline_kp(s, noise=0.05, every=5, bias=0.25) for s in range(1, 31)]
    fitted = [k for k in kps if k is not None and (k["switch_instants"] or {}).get("stderr_parts")]
    assert len(fitted) >= 25, f"only {len(fitted)} of 30 seeds have the joint fit's instants"
    err = np.array([k["value"] - PLANT.gain for k in fitted])
    si = [k["switch_instants"] for k in fitted]
    se_fit = np.array([math.hypot(s["period_stderr"], s["stderr_parts"]["fit"]) for s in si])
    se_all = np.array([k["stderr"] for k in fitted])
    parts = np.array([[s["stderr_parts"][p] for p in ("fit", "crossing_scatter")] for s in si])
    common = np.array([s["stderr_parts"]["crossing_common"] for s in si])
    # the parts add in quadrature to the instants' standard error
    assert np.allclose(
        np.hypot(np.hypot(parts[:, 0], parts[:, 1]), common), [s["stderr"] for s in si]
    )
    z_fit = float(np.sqrt(np.mean((err / se_fit) ** 2)))
    z_all = float(np.sqrt(np.mean((err / se_all) ** 2)))
    assert z_fit > 2.0, z_fit
    assert 0.7 < z_all < 1.4, z_all
    assert float(np.median(common / parts[:, 0])) > 1.0  # the common error dominates here


def _switch_slopes(bias: float, sigma: float) -> dict[int, float]:
    """``|dy/dt|`` at the relay's rising (+1) and falling (-1) switches, noise-free."""
    Ku, wu = PLANT.ultimate()
    pu = 2 * math.pi / wu
    relay = Relay(h=1.0, delta_i=bias, hysteresis=3 * sigma)
    sim = simulate(
        PLANT, relay, duration=20 * pu, scan_time=0.05, u0=50.0, y0=20.0, pre_time=5 * pu
    )
    du = np.diff(sim.u)
    k = np.nonzero(du)[0]
    dy = np.abs(np.gradient(sim.y, sim.t))
    return {d: float(np.median(dy[k[np.sign(du[k]) == d]])) for d in (1, -1)}


@pytest.mark.parametrize(("noise", "every"), [(0.02, 10), (0.05, 5)])
def test_the_switching_levels_error_is_the_one_level_sd_gives(noise: float, every: int):
    """The crossings' error common to a direction, from its switching level
    (``relayid.fit.instants.level_sd``): over 30 seeds of the FOPDT stored every ``every``-th
    scan (bias 0.05), the levels :func:`relayid.segment.find_relay_tests` estimated from the
    brackets against the relay's true ones (``delta_i +- hysteresis``), in noise standard
    deviations.  Their spread about their mean is the one ``level_sd`` gives from where the
    crossings fell in their brackets (measured 2026-12-25: 0.74 and 0.60 against 0.75 and 0.60
    every 10th at N/S 2 %; 0.33 and 0.30 against 0.26 and 0.26 every 5th at N/S 5 %), within
    0.75-1.35 (30 seeds: the spread's own error is about 13 %), and their mean (the early
    switch on a noisy ``e``, the crossings' bias) within one noise standard deviation."""
    from relayid.fit.instants import level_sd
    from relayid.segment import find_relay_tests

    Ku, _wu = PLANT.ultimate()
    bias, sigma = 0.05, noise * 4 / (math.pi * Ku)
    slope = _switch_slopes(bias, sigma)
    errs: dict[int, list[float]] = {1: [], -1: []}
    pred: dict[int, list[float]] = {1: [], -1: []}
    for seed in range(1, 31):
        rec = _stored_recording(seed, noise, every, bias, "levels")
        t = max(find_relay_tests(rec), key=lambda t: t.switches_up.size)
        geo = t.switch_geometry
        assert geo is not None  # the instants were reconstructed
        for d, br, sw, level, true in (
            (1, geo.up, t.switches_up, geo.level_up, bias + 3 * sigma),
            (-1, geo.down, t.switches_down, geo.level_down, bias - 3 * sigma),
        ):
            nt = sigma / slope[d]
            m = min(sw.size, br.t_lo.size)
            pred[d].append(level_sd((sw[:m] - br.t_lo[:m]) / nt, (br.t_hi[:m] - sw[:m]) / nt))
            errs[d].append((level - true) / sigma)
    for d in (1, -1):
        e, p = np.array(errs[d]), np.array(pred[d])
        ratio = float(np.std(e, ddof=1) / np.sqrt(np.mean(p**2)))
        assert 0.75 < ratio < 1.35, (d, ratio)
        assert abs(float(np.mean(e))) < 1.0, (d, float(np.mean(e)))
