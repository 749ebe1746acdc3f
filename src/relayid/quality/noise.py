"""The noise of ``y`` in a relay test (:func:`noise_level`): its sd from the baseline or, where
the baseline disagrees or is silent, from inside the test (the periods' deviation from their
synchronous mean), the bias it puts on the peak-to-peak amplitude, and the
``noisy-amplitude`` warning."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..records import Recording, RelayTest, Warning_
from ..results import NoiseLevel
from ..sampling import value_step


def noise_level(rec: Recording, test: RelayTest, a: float) -> NoiseLevel:
    """Measurement noise of ``y`` and the noise-to-signal ratio ``N/S = sigma / a``, from the
    baseline and from inside the test, and the bias of the peak-to-peak ``a`` it causes.

    The baseline's (``relay.noise_std``: the spread of sample-to-sample differences; 0 on a
    noise-free baseline) is kept when the test agrees with it.  Inside the test
    (:func:`~relayid.estimate.test_noise_std`: the residual around a locally smooth waveform,
    which does not read the steps of a coarse log, compression or rounding as noise) is taken
    when there is no baseline, or the two disagree by more than a factor of 2 -- a silent
    baseline (a log that holds y at 0 before the test) says nothing of the noise inside it.
    Rounding: when ``y`` moves in steps of ``q`` (``quantised-y``), its variance ``q^2/12``
    is reported apart, as ``rounding_std``, and taken out of the in-test estimate; an in-test
    residual below ``0.8 q`` is the rounding's alone (0: noise under about one step is not
    resolved).  ``synchronous_std``: the residual about the period-synchronous
    mean waveform (noise of any colour plus the loop's period-to-period variation; None on a
    log of fewer than 100 samples a period, where the alignment of the samples is not exact).
    ``amplitude_bias``: see :func:`_amplitude_bias`.
    """
    from ..estimate import test_noise_std

    seg = rec.y_logged.window(test.periods[0].start, test.periods[-1].end)
    samp = test.sampling.signals.get("y") if test.sampling is not None else None
    regular = samp is None or samp.kind == "regular"
    q = value_step(seg.values) if seg.values.size > 20 and regular else None
    has_base = test.baseline_span is not None and test.noise_source.startswith("baseline")
    base = test.noise_std if has_base else None
    if not regular:  # compressed: no noise within the archive's deviation (as the baseline's)
        sigma, source = test_noise_std(rec, test, test.periods[0].start, test.periods[-1].end)
        return NoiseLevel(sigma, source, sigma / a if a > 0 else None, None, baseline_std=base)
    inside, _ = test_noise_std(rec, test, test.periods[0].start, test.periods[-1].end)
    if q is not None:
        # the MAD of differences of a rounded y moves in steps of about q/2: a residual below
        # 0.8 q is the rounding's (clean logs gave up to 0.61 q), not noise
        inside = 0.0 if inside < 0.8 * q else _less_rounding(inside, q)
    sync = _synchronous(seg.t, seg.values, test)
    pu = float(np.median([p.length for p in test.periods]))
    dt = float(np.median(np.diff(seg.t))) if seg.t.size > 1 else math.inf
    coarse = pu / dt < 100
    if base is not None and test.noise_source == "baseline" and _agree(base, inside, a, coarse):
        sigma, source = base, "baseline"
    else:
        sigma, source = inside, "residual"
    bias = None
    if sync is not None:
        b = _amplitude_bias(sync.waves, sigma, sync.m)
        bias = b / (a - b) if a > b else None
    return NoiseLevel(
        std=sigma,
        source=source,
        noise_to_signal=sigma / a if a > 0 else None,
        rounding_std=q / math.sqrt(12.0) if q is not None else None,
        baseline_std=base,
        in_test_std=inside,
        synchronous_std=sync.std if sync is not None and sync.exact else None,
        amplitude_bias=bias,
    )


def _less_rounding(sigma: float, q: float) -> float:
    """A residual's noise with the rounding's ``q^2/12`` taken out [y]."""
    return math.sqrt(max(sigma * sigma - q * q / 12.0, 0.0))


def _agree(base: float, inside: float, a: float, coarse: bool) -> bool:
    """The baseline's noise and the in-test one agree within a factor of 2.  Below a floor
    they are none: 0.1 % of ``a``, 1 % on a ``coarse`` log (fewer than 100 samples a period),
    whose waveform leaves 0.3-0.4 % of ``a`` in the in-test estimate (the higher differences of
    clean SOPDT and FOPDT tests stored at every 20th scan in tests/test_sampling.py)."""
    floor = (1e-2 if coarse else 1e-3) * a
    return max(inside, floor) <= 2.0 * max(base, floor) and max(base, floor) <= 2.0 * max(
        inside, floor
    )


class _Synchronous(NamedTuple):
    """The period-synchronous mean waveform of y: the robust sd of the residuals about it [y]
    (corrected for each sample's own share of the mean), the mean waveform of each half-cycle
    kind (after a rising, after a falling switch; [y], one value a sample interval), the fewest
    half-cycles of a kind (``m``) and whether the alignment is exact (100 or more samples a
    period)."""

    std: float
    waves: tuple[np.ndarray, ...]
    m: int
    exact: bool


def _synchronous(t: np.ndarray, v: np.ndarray, test: RelayTest) -> _Synchronous | None:
    """:class:`_Synchronous` of the samples ``(t, v)`` of the settled periods (None: fewer than
    two half-cycles of a kind, or fewer than 8 samples a half-cycle).

    Each half-cycle (switch to switch) is aligned on its switches: a sample in its first half
    at its time since the switch that opened it, one in its second half at its time to the
    switch that closes it (on the median half-cycle), so that the response to either switch
    lines up exactly whatever the half-cycle's length; the mean of each sample interval's bin
    is interpolated at each sample."""
    groups: dict[bool, list[tuple[np.ndarray, np.ndarray, float, float]]] = {}
    for p in test.periods:
        mid = p.switch_down if p.rising_first else p.switch_up
        assert mid is not None
        for rising, t0, t1 in ((p.rising_first, p.start, mid), (not p.rising_first, mid, p.end)):
            i0, i1 = np.searchsorted(t, [t0, t1])
            groups.setdefault(rising, []).append((t[i0:i1], v[i0:i1], t0, t1))
    if len(t) < 2 or any(len(h) < 2 for h in groups.values()):
        return None
    dt = float(np.median(np.diff(t)))
    res, waves, counts = [], [], []
    for hs in groups.values():
        lm = float(np.median([t1 - t0 for _, _, t0, t1 in hs]))
        nb = int(round(lm / dt)) if dt > 0 else 0
        if nb < 8:
            return None
        x = np.concatenate(
            [np.where(tt - t0 < 0.5 * (t1 - t0), tt - t0, lm - (t1 - tt)) for tt, _, t0, t1 in hs]
        )
        x = np.clip(x / lm, 0.0, 1.0 - 1e-12)
        vals = np.concatenate([h[1] for h in hs])
        b = (x * nb).astype(int)
        cnt = np.bincount(b, minlength=nb)
        tot = np.bincount(b, vals, minlength=nb)
        ok = cnt > 0
        c = (np.arange(nb) + 0.5) / nb
        mean = np.interp(c, c[ok], tot[ok] / cnt[ok])
        m = len(hs)
        res.append((vals - np.interp(x, c, mean)) * math.sqrt(m / (m - 1.0)))
        waves.append(mean)
        counts.append(m)
    r = np.concatenate(res)
    std = float(1.4826 * np.median(np.abs(r - np.median(r))))
    pu = float(np.median([p.length for p in test.periods]))
    return _Synchronous(std, tuple(waves), min(counts), pu / dt >= 100)


def _amplitude_bias(waves: tuple[np.ndarray, ...], sigma: float, m: int, draws: int = 256) -> float:
    """The upward bias [y] of the half peak-to-peak ``a`` that white noise of sd ``sigma``
    [y] causes on the mean waveforms ``waves`` (one value a sample interval): half the sum of
    how far the largest and the smallest noisy sample of a cycle overshoot its extremes,
    averaged over ``draws`` seeded noise draws (deterministic).  A mean of ``m`` cycles keeps
    noise of sd ``sigma/sqrt(m)``, which lifts its own extremes: that share is added back."""
    if not sigma > 0:
        return 0.0
    w = np.concatenate(waves)
    rng = np.random.default_rng(0)

    def extreme(x: np.ndarray, s: float) -> float:
        """The mean over the draws of the largest of ``x`` plus noise (draws in batches of
        at most 10^6 numbers)."""
        per = max(1, min(draws, 1_000_000 // x.size))
        tops = [
            np.max(x + s * rng.standard_normal((min(per, draws - k), x.size)), axis=1)
            for k in range(0, draws, per)
        ]
        return float(np.concatenate(tops).mean())

    def overshoot(s: float) -> float:
        up = extreme(w[w >= w.max() - 6.0 * s], s) - float(w.max())
        down = extreme(-w[w <= w.min() + 6.0 * s], s) + float(w.min())
        return 0.5 * (up + down)

    return overshoot(sigma) + overshoot(sigma / math.sqrt(m))


def _noisy_amplitude(noise: NoiseLevel, ku_fundamental: float | None) -> Warning_ | None:
    """``noisy-amplitude``: the noise biases the peak-to-peak ``a`` by 1 % or more (by
    :func:`_amplitude_bias`; where that is not measured, a noise-to-signal ratio over 1 %),
    with how much, and ``Ku_fundamental`` (value ``ku_fundamental``) as the better figure.
    None: not."""
    ns, bias = noise.noise_to_signal, noise.amplitude_bias
    if not (bias >= 0.01 if bias is not None else ns is not None and ns > 0.01):
        return None
    where = "from the baseline" if noise.source == "baseline" else "inside the test"
    if noise.source != "baseline" and noise.baseline_std is not None:
        where += (
            "; the baseline before it is silent"
            if noise.baseline_std == 0
            else f"; the baseline's {noise.baseline_std:.3g} disagrees"
        )
    how = (
        f"biased up by about {100 * bias:.2g} % (Ku = 4h/(pi a) about "
        f"{100 * bias / (1 + bias):.2g} % low)"
        if bias is not None
        else "biased up"
    )
    kf = f" = {ku_fundamental:.4g}" if ku_fundamental is not None else ""
    return Warning_(
        "noisy-amplitude",
        f"noise sd {noise.std:.3g} ({where}; noise-to-signal {ns:.3g}): the peak-to-peak a is "
        f"{how}; Ku_fundamental{kf}, from the amplitude of the fundamental that the noise "
        "averages out of, and the exact identification's ultimate point are the better figures",
    )
