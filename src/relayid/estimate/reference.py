"""The operating point the area-ratio ``Kp`` is taken against, with its standard errors: the
steady baseline's (batch means) or the settled phase before (the two-step test), and the
measurement noise of ``y`` from the test itself."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..records import Recording, RelayTest
from ..segment import post_test_y0
from .periods import PeriodValues


@dataclass(frozen=True)
class KpReference:
    """The operating point the area ratio is taken against, with its standard errors.

    ``source`` is ``"baseline"`` (the steady data before the test, or the user's ``u0/y0``) or
    ``"previous-phase"`` (the settled oscillation of the phase before, with the same relay
    levels: the paper's two-step procedure measures the input bias against the symmetric
    output-biased oscillation, which holds the nonlinear process at its operating point).
    """

    u: float
    y: float
    sigma_u: float
    sigma_y: float
    source: str
    noise_rate: float = 0.0  # [y^2 s] variance of the time integral of the noise of y, per s
    dof: float = math.inf  # degrees of freedom of sigma_u, sigma_y (inf: exact)
    rate_dof: float = math.inf  # of noise_rate


def baseline_reference(rec: Recording, test: RelayTest, blocks: int = 10) -> KpReference:
    """``(u0, y0)`` of ``test`` with their standard errors, and the noise rate of ``y``.

    The standard errors come from batch means of the baseline segment (cut into ``blocks``
    pieces), which keeps them honest when the baseline noise is correlated (a PI loop in
    normal operation); the same batch means give the long-run variance of the noise, i.e. the
    variance of ``int noise dt`` per second (``sigma^2 dt`` for white noise).  Without a
    baseline segment the standard errors are 0 and the noise rate is ``sigma^2 dt`` from the
    residual noise of the test (white noise assumed).  A user's ``u0/y0`` are taken as exact.
    """
    su = sy = 0.0
    rate = math.nan
    dof = rate_dof = math.inf
    if test.baseline_span is not None:
        a, b = test.baseline_span
        b = float(np.nextafter(b, -np.inf))  # b is the first relay step
        for sig, attr in ((rec.y, "y"), (rec.u, "u")):
            w = sig.window(a, b)
            seg = w.values
            if seg.size >= 2 * blocks:
                parts = np.array_split(np.arange(seg.size), blocks)
                m = np.array([seg[p].mean() for p in parts])
                se = float(np.std(m, ddof=1) / math.sqrt(blocks))
                if attr == "y":
                    dur = float(w.t[-1] - w.t[0]) / blocks
                    rate = float(np.var(m, ddof=1)) * dur
                    dof = rate_dof = blocks - 1.0
            elif seg.size >= 2:
                se = float(np.std(seg, ddof=1) / math.sqrt(seg.size))
                if attr == "y":
                    dof = seg.size - 1.0
            else:
                se = 0.0
            if attr == "y":
                sy = se
            else:
                su = se
        if test.baseline_source.startswith("post-test"):
            # the steady state after the test may still carry the end of a decay: the mean of
            # its last tenth (y0) against that of the whole stretch read is a systematic error
            tail = rec.y.window(a, test.baseline_span[1]).values
            if tail.size >= 3:
                sy = math.hypot(sy, float(np.mean(tail)) - post_test_y0(tail))
        if "user" in test.baseline_source:
            su, sy = 0.0, 0.0
    if not math.isfinite(rate):
        ys = rec.y_logged.window(test.start, test.end)
        sigma, _src = test_noise_std(rec, test, test.start, test.end)
        dt = float(ys.t[-1] - ys.t[0]) / (ys.t.size - 1) if ys.t.size > 1 else 0.0
        rate = sigma * sigma * dt
        rate_dof = math.inf  # from thousands of samples of the test
    return KpReference(test.u0, test.y0, su, sy, "baseline", rate, dof, rate_dof)


def test_noise_std(rec: Recording, test: RelayTest, a: float, b: float) -> tuple[float, str]:
    """The measurement noise of ``y`` from the test itself over ``[a, b]`` [y], and how.

    A smooth oscillation sampled fast has second differences far below the noise:
    ``1.4826 MAD(d2 y) / sqrt(6)``.  A coarse log (fewer than 100 samples a period) has
    second differences of the waveform itself; higher differences of a smooth waveform shrink
    with their order while those of white noise grow as ``sqrt(C(2k, k))``, so the smallest of
    the estimates of orders 2 to 4 is taken -- the sampling's steps are not noise.  A
    compressed or exception-reported ``y`` holds no noise within its deviation: its noise is
    the baseline's (0 when the archive did not keep it).
    """
    from math import comb

    seg = rec.y_logged.window(a, b)
    v = seg.values
    samp = test.sampling.signals.get("y") if test.sampling is not None else None
    if samp is not None and samp.kind not in ("regular",):
        return test.noise_std, f"{test.noise_source} (y is {samp.kind}: no noise in the test)"
    pu = float(np.median([p.length for p in test.periods])) if test.periods else math.inf
    dt = float(np.median(np.diff(seg.t))) if seg.t.size > 1 else 0.0
    orders = (2, 3, 4) if dt > pu / 100 else (2,)
    best = math.inf
    for k in orders:
        dk = np.diff(v, k)
        if dk.size:
            est = float(1.4826 * np.median(np.abs(dk - np.median(dk))) / math.sqrt(comb(2 * k, k)))
            best = min(best, est)
    return (best if math.isfinite(best) else 0.0), "residual"


def phase_reference(
    pv: PeriodValues, test: RelayTest, noise_rate: float, rate_dof: float = math.inf
) -> KpReference:
    """The mean ``u`` and ``y`` of a settled phase, for the phase after it (two-step test)."""
    has = np.isfinite(pv.win_len)
    L = pv.win_len[has]
    mu = test.u0 + pv.int_u[has] / L
    my = test.y0 + pv.int_y[has] / L
    n = int(has.sum())

    def se(x: np.ndarray) -> float:
        return float(np.std(x, ddof=1) / math.sqrt(n)) if n > 1 else 0.0

    return KpReference(
        float(np.sum(mu * L) / L.sum()),
        float(np.sum(my * L) / L.sum()),
        se(mu),
        se(my),
        "previous-phase",
        noise_rate,
        max(n - 1.0, 1.0),
        rate_dof,
    )
