"""A relay-test log prepared for the output-error fits: ``u`` on its uniform grid, or as a step
signal of its changes (events), and the kept samples of ``y`` with their weights."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numerics.lti import EventInput, event_input
from ..errors import FitError


@dataclass(frozen=True)
class OutputErrorData:
    """A relay-test log prepared for output-error fits.

    On a regular log whose ``u`` changes often (at one sample in :data:`EVENTS_BELOW` or more)
    ``v`` is ``u - u0`` on the uniform grid ``t0 + k Ts`` of ``u``'s own samples, and ``y``
    holds the observed ``y - y0`` at times ``ty`` inside the fit window, ``idx`` their grid
    indices.  When ``u`` changes seldom (a relay: a few times a period), is irregular (stored
    on change, or carrying reconstructed switch instants) or ``y`` is not on ``u``'s grid,
    ``events`` holds ``u - u0`` as a step signal of arbitrary instants and the model is
    simulated exactly at ``ty`` (:func:`event_response`); ``weight`` then gives each sample of
    ``y`` the time it stands for (half the interval to each neighbour, mean 1), so that the
    dense stretches of a compressed ``y`` do not outweigh the sparse ones.
    """

    Ts: float
    t0: float
    v: np.ndarray
    ty: np.ndarray
    y: np.ndarray
    idx: np.ndarray | None
    scale: float  # [y] rms of y about its mean over the fit window (normalisation)
    events: EventInput | None = None
    weight: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.y.size)


def _time_weights(t: np.ndarray) -> np.ndarray | None:
    """Half the interval to each neighbour, normalised to mean 1 (None when uniform)."""
    if t.size < 3:
        return None
    d = np.diff(t)
    w = 0.5 * (np.r_[d[0], d] + np.r_[d, d[-1]])
    m = float(np.mean(w))
    if not m > 0 or np.max(np.abs(w - m)) <= 1e-3 * m:
        return None
    out_: np.ndarray = w / m
    return out_


#: a regular log whose u changes at fewer than one sample in this many is fitted as events:
#: the same zero-order-hold model, simulated at the kept samples of y alone (time linear in
#: those and the changes, not in every sample of u) with exact Jacobians.  On Example 3 at a
#: 1 ms scan (168,000 samples, benchmarks/bench_output_error.py) identify() took 1.68 s on the
#: grid and 0.27 s as events.
EVENTS_BELOW = 8


def output_error_data(
    tu: np.ndarray,
    u: np.ndarray,
    ty: np.ndarray,
    y: np.ndarray,
    *,
    u0: float,
    y0: float,
    start: float,
    end: float,
    fit_from: float | None = None,
    max_samples: int = 6000,
    switches: EventInput | None = None,
) -> OutputErrorData:
    """Prepare the samples of ``u`` (step-hold) and ``y`` in ``[start, end]`` for
    :func:`fit_output_error`; residuals count from ``fit_from`` (default ``start``).  The plant is
    assumed at rest at ``(u0, y0)`` before ``start``.  The model is simulated on every sample of
    ``u``; of the samples of ``y``, every m-th is kept so that at most ``max_samples`` residuals
    remain (the cost of the least-squares steps grows with them, their information hardly).

    ``switches`` (:func:`relayid.switching.switch_events`): ``u`` as events whose relay
    switches were reconstructed from ``y`` and may move inside their log intervals (see
    :class:`EventInput`).

    Raises
    ------
    FitError
        Too few samples of ``u`` or ``y`` in the window.
    """
    i0, i1 = np.searchsorted(tu, [start, end], side="left")
    i1 = int(np.searchsorted(tu, end, side="right"))
    if i1 - i0 < 4 and switches is None:
        raise FitError("output-error: fewer than 4 samples of u in the fit window")
    tw = tu[i0:i1]
    dts = np.diff(tw)
    Ts = float(np.median(dts)) if dts.size else 0.0
    regular_u = dts.size >= 3 and Ts > 0 and bool(np.max(np.abs(dts - Ts)) <= 1e-3 * Ts)
    lo = start if fit_from is None else max(start, fit_from)
    k0 = int(np.searchsorted(ty, lo, side="left"))
    if regular_u and switches is None:
        grid = _grid_data(tu, u, ty, y, u0, y0, start, end, i0, i1, k0, Ts, max_samples)
        if grid is not None:
            return grid
    # irregular u, or y off u's grid: u as events, the model simulated exactly at y's times
    ev = switches if switches is not None else event_input(tu, u, u0, start, end)
    k1 = int(np.searchsorted(ty, end, side="right"))
    step = max(1, int(math.ceil((k1 - k0) / max_samples)))
    tyw, yw = ty[k0:k1:step], y[k0:k1:step] - y0
    if tyw.size < 4:
        raise FitError("output-error: fewer than 4 samples of y in the fit window")
    if ev.t.size == 0:
        raise FitError("output-error: u does not change in the fit window")
    scale = float(np.sqrt(np.mean((yw - np.mean(yw)) ** 2)))
    return OutputErrorData(
        Ts if Ts > 0 else float(end - start),
        float(start),
        np.zeros(0),
        tyw,
        yw,
        None,
        scale if scale > 0 else 1.0,
        ev,
        _time_weights(tyw),
    )


def _grid_data(
    tu: np.ndarray,
    u: np.ndarray,
    ty: np.ndarray,
    y: np.ndarray,
    u0: float,
    y0: float,
    start: float,
    end: float,
    i0: int,
    i1: int,
    k0: int,
    Ts: float,
    max_samples: int,
) -> OutputErrorData | None:
    """:func:`output_error_data` of a regular ``u`` (samples ``i0:i1``, period ``Ts``) when the
    kept samples of ``y`` (from ``k0``) fall on its grid; None when they do not."""
    t0, v = float(tu[i0]), u[i0:i1] - u0
    k1 = int(np.searchsorted(ty, min(end, t0 + Ts * (v.size - 1)), side="right"))
    step = max(1, int(math.ceil((k1 - k0) / max_samples)))
    tyw, yw = ty[k0:k1:step], y[k0:k1:step] - y0
    if tyw.size < 4:
        raise FitError("output-error: fewer than 4 samples of y in the fit window")
    pos = (tyw - t0) / Ts
    idx = np.rint(pos).astype(np.int64)
    if not (bool(np.all(np.abs(pos - idx) < 1e-6)) and idx.min() >= 0 and idx.max() < v.size):
        return None
    scale = float(np.sqrt(np.mean((yw - np.mean(yw)) ** 2)))
    # a relay's u changes a few times a period: the structures are then simulated from its
    # changes at the samples of y alone, with exact Jacobians (the grid stays for a Plant)
    few = np.count_nonzero(np.diff(v)) <= v.size // EVENTS_BELOW
    ev = event_input(tu, u, u0, start, end) if few else None
    return OutputErrorData(
        Ts,
        t0,
        np.ascontiguousarray(v, float),
        tyw,
        yw,
        idx,
        scale if scale > 0 else 1.0,
        ev if ev is not None and ev.t.size else None,
    )
