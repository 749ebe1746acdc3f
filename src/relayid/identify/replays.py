"""The replay of the relay test on a model: the same relay, scan and baseline re-simulated,
its period, amplitude and duty ratio against the measured ones (the settled cycle, or the
logged periods of a short test)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import fit as _fit
from .._json import finite_or_none as _num
from ..plant import Plant
from ..records import Estimate, ModelFit, Recording, RelayTest
from ..results import (
    Oscillation,
    Replay,
)
from .choice import EVIDENCE_CAP


def _cycle_stats(
    t: np.ndarray, u: np.ndarray, y: np.ndarray, mid: float, noise: _LoggedNoise | None = None
) -> dict[str, float]:
    """Period, half peak-to-peak amplitude of y (as a log with ``noise`` would show it) and
    duty ratio of the last half of a test."""
    du = np.diff(u)
    up = t[1:][du > 0]
    dn = t[1:][du < 0]
    up = up[up >= mid]
    if up.size < 3:
        raise ValueError("the replayed loop does not oscillate")
    P, A, S, duty = [], [], [], []
    for a, b in zip(up[:-1], up[1:], strict=True):
        d = dn[(dn > a) & (dn < b)]
        if d.size != 1:
            continue
        seg = y[(t >= a) & (t <= b)]
        P.append(b - a)
        amp, sd = noise.half_ptp(seg) if noise is not None else (0.5 * float(np.ptp(seg)), 0.0)
        A.append(amp)
        S.append(sd)
        duty.append((d[0] - a) / (b - a))
    if not P:
        raise ValueError("the replayed loop has no clean period")
    return {
        "period": float(np.mean(P)),
        "amplitude": float(np.mean(A)),
        "duty": float(np.mean(duty)),
        "amplitude_sd": float(np.sqrt(np.mean(np.square(S)))),
    }


@dataclass(frozen=True)
class _LoggedNoise:
    """The log's view of a replayed ``y``: sampled every ``every``-th scan of the replay with
    Gaussian noise of ``std`` [y] (the test's).  The half peak-to-peak of a noisy log is
    biased upward (by 5-7 % at a noise-to-signal ratio of 4 % and 200 samples a period);
    compared with the noise-free replay it made right models miss the amplitude."""

    std: float
    every: int = 1
    draws: int = 64

    def half_ptp(self, seg: np.ndarray) -> tuple[float, float]:
        """The expected half peak-to-peak of ``seg`` as logged and its standard deviation
        from period to period (a fixed seed: reproducible)."""
        seg = seg[:: max(1, self.every)]
        if not self.std > 0 or seg.size < 2:
            return (0.5 * float(np.ptp(seg)) if seg.size else math.nan), 0.0
        rng = np.random.default_rng(0)
        noisy = seg + self.std * rng.standard_normal((self.draws, seg.size))
        half = 0.5 * np.ptp(noisy, axis=1)
        return float(np.mean(half)), float(np.std(half))


def _logged_noise(rec: Recording, test: RelayTest, ts: float) -> _LoggedNoise:
    """How the log samples the replay: the test's noise and the log's interval of ``y`` (a
    compressed or on-change ``y``: as replayed, its amplitude read between its kept values)."""
    samp = test.sampling
    sy = samp.signals.get("y") if samp is not None else None
    if sy is not None and not sy.regular:
        return _LoggedNoise(0.0)
    ty = rec.y.window(test.start, test.end).t
    dt = float(np.median(np.diff(ty))) if ty.size > 1 else ts
    return _LoggedNoise(float(test.noise_std or 0.0), max(1, int(round(dt / ts))))


def _replay_scans(rec: Recording, test: RelayTest, pu: float) -> list[tuple[float, str]]:
    """The scans [s] the replay may act at, with how each was found.  ``--scan-time``: that
    scan alone ("given").  A scan the log shows -- an archive's grid, or the interval of ``u``
    logged at the scan -- is the relay's or a multiple of it (a log of every n-th scan): it,
    its half and quarter, and 500 actions a period ("grid", "log interval", "... / n",
    "fine").  Unknown (a coarse or on-change log of ``u``): 500 actions a period ("unknown"),
    and the log interval of a regular ``u``.  A scan of more than a tenth of the period is no
    relay's that gives a usable test."""
    if not pu > 0:
        raise ValueError("no time base to replay on")
    samp = test.sampling
    scan = samp.scan_s if samp is not None else None
    if scan is not None and str(samp.scan_source).startswith("user") and scan <= pu / 10:
        return [(float(scan), "given")]
    u_regular = samp is None or samp.signals["u"].regular
    dt_u = float(np.median(np.diff(rec.u.t))) if rec.u.t.size > 1 else math.nan
    out: list[tuple[float, str]] = []
    if scan is not None and scan > 0:
        out += [(scan / n, "grid" + (f" / {n}" if n > 1 else "")) for n in (1, 2, 4)]
        out.append((pu / 500, "fine"))
    elif test.switch_source == "logged" and u_regular and dt_u > 0:
        out += [(dt_u / n, "log interval" + (f" / {n}" if n > 1 else "")) for n in (1, 2, 4)]
        out.append((pu / 500, "fine"))
    else:
        out.append((pu / 500, "unknown"))
        if u_regular and dt_u > 0:
            out.append((dt_u, "log interval"))
    kept = [
        (ts * max(1, math.floor(pu / (MAX_REPLAY_SCANS * ts))), src)
        for ts, src in out
        if 0 < ts <= pu / 10
    ]
    return kept or [(pu / 500, "unknown")]


#: the replay acts at the controller's scan up to this many scans a period (then at a
#: multiple of it: a switch comes late by at most 0.05 % of a period)
MAX_REPLAY_SCANS = 2000


def _replay_relay(rec: Recording, test: RelayTest, model: ModelFit | None) -> Any:
    """The test's relay as the simulator takes it (setpoint ``y0``): the switching level moved
    by the setpoint's offset and by a fitted offset of ``y``."""
    from ..simulate import Relay

    sp_off = 0.0
    if rec.sp is not None and rec.sp.t.size:
        sp_off = float(np.median(rec.sp.window(test.start, test.end).values)) - test.y0
    if model is not None:
        # a fit with an offset of y (no steady baseline: y0 a guess) replays about its own
        # rest point: its curve is y0 + offset + G (u - u0), so the levels of e move by it
        sp_off -= float((model.fit_quality or {}).get("y_offset") or 0.0)
    return Relay(
        h=test.h,
        delta_i=test.delta_i - test.action * sp_off,
        delta_o=test.delta_o,
        hysteresis=max(test.hysteresis, 0.0),  # a coarse log can leave it a little below 0
    )


def _logged_switches(test: RelayTest) -> tuple[np.ndarray, bool]:
    """The switch instants after the step into the test, in time order, and whether ``u``
    went high at that step."""
    eps = 1e-9 * max(1.0, abs(test.start))
    up = np.asarray(test.switches_up, float)
    dn = np.asarray(test.switches_down, float)
    up, dn = up[up > test.start + eps], dn[dn > test.start + eps]
    first_high = bool(dn.size and (not up.size or dn[0] < up[0]))
    return np.sort(np.r_[up, dn]), first_high


def _against_log(
    test: RelayTest,
    t: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    logged: np.ndarray,
    noise: _LoggedNoise,
) -> tuple[dict[str, float], dict[str, float], float, int]:
    """A short test's replay from the step into it (``t`` from 0 at ``test.start``) against
    the log: the means over the logged periods of the replay's period length, duty and half
    peak-to-peak of ``y`` (the same periods by switch count), the log's length and duty, the
    largest distance of a replayed switch from the logged one [fraction of the mean period] up
    to the last period's end, and the number of periods compared."""
    du = np.diff(u)
    rs = t[1:][du != 0] + test.start
    got: dict[str, list[float]] = {"period": [], "amplitude": [], "duty": [], "amplitude_sd": []}
    last = 0
    for p in test.periods:
        i0 = int(np.argmin(np.abs(logged - p.start)))
        if i0 + 2 >= rs.size or i0 + 2 >= logged.size:
            raise ValueError(
                f"the replayed loop stops switching after {rs.size} of the log's "
                f"{logged.size} switches"
            )
        a, m, b = rs[i0 : i0 + 3]
        got["period"].append(b - a)
        got["duty"].append(((m - a) if p.rising_first else (b - m)) / (b - a))
        seg = y[(t + test.start >= a) & (t + test.start <= b)]
        amp, sd = noise.half_ptp(seg)
        got["amplitude"].append(amp)
        got["amplitude_sd"].append(sd)
        last = max(last, i0 + 2)
    pm = float(np.mean([p.length for p in test.periods]))
    worst = float(np.max(np.abs(rs[: last + 1] - logged[: last + 1]))) / pm
    meas = {"period": pm, "duty": float(np.mean([p.duty for p in test.periods]))}
    out = {k: float(np.mean(v)) for k, v in got.items()}
    out["amplitude_sd"] = float(np.sqrt(np.mean(np.square(got["amplitude_sd"]))))
    return out, meas, worst, len(test.periods)


def _loop(
    plant: Plant,
    model: ModelFit | None,
    relay: Any,
    test: RelayTest,
    dur: float,
    ts: float,
    first_high: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, u, y)`` of the relay loop on the model (a half-cycle at a time) or the plant."""
    from ..simulate import relay_loop, simulate

    kw: dict[str, Any] = {
        "duration": dur,
        "scan_time": ts,
        "u0": test.u0,
        "y0": test.y0,
        "action": test.action,
    }
    if model is not None and model.structure in _fit.STRUCTURES:
        x = [float(model.params[k]) for k in _fit.STRUCTURES[model.structure]]
        return relay_loop(model.structure, x, relay, first_high=first_high, **kw)
    sim = simulate(plant, relay, **kw)
    return sim.t, sim.u, sim.y


def replay(
    rec: Recording,
    test: RelayTest,
    estimates: Mapping[str, Estimate],
    plant: Plant,
    model: ModelFit | None = None,
    *,
    tolerance: float = 0.05,
) -> Replay:
    """Re-simulate the relay test on ``plant`` and compare it with the measured one.

    Returns the measured and replayed :class:`~relayid.results.Oscillation` (``period`` [s],
    ``amplitude`` [y], ``duty``: fraction of the period with ``u`` high), their relative
    errors and ``scan_time_s``, the scan the relay acted at: the one given, else the first of
    the scans the log allows (:func:`_replay_scans`: the log's own first) at which the replay
    passes within ``tolerance`` (:meth:`~relayid.results.Replay.passes`), or the closest
    (``scan_source`` says which); a multiple of it beyond 2000 scans a period.
    ``compared``: "settled cycle" -- the last half of a replay over the test's length (at most
    30 periods) when it holds three rising switches -- or, for a test too short for that,
    "logged periods": the replay from the step into the test, at the log's first level, over
    the test's length, against the log's own periods (their length, duty and amplitude) and
    switch instants (``switch_rel_error``).  The replayed amplitude is as the log would show
    it: sampled at the log's interval, with the test's noise.  ``model``: the fit ``plant`` is
    made of, whose structure is replayed a half-cycle at a time
    (:func:`relayid.simulate.relay_loop`, the same scans and switches as ``simulate``).
    """
    pu = float(np.mean([p.length for p in test.periods]))
    best: Replay | None = None
    first_err: ValueError | None = None
    for ts, source in _replay_scans(rec, test, pu):
        try:
            rp = _replay_at(rec, test, estimates, plant, model, ts, source)
        except ValueError as err:
            first_err = first_err or err
            continue
        if rp.passes(tolerance, EVIDENCE_CAP):
            return rp  # the first scan the log allows that the model replays at
        w, wb = rp.worst_rel_error(), best.worst_rel_error() if best is not None else None
        if best is None or (w is not None and (wb is None or w < wb)):
            best = rp
    if best is None:
        raise first_err or ValueError("no time base to replay on")
    return best


def _replay_at(
    rec: Recording,
    test: RelayTest,
    estimates: Mapping[str, Estimate],
    plant: Plant,
    model: ModelFit | None,
    ts: float,
    scan_source: str,
) -> Replay:
    """The replay of :func:`replay` at the scan ``ts`` [s]."""
    ps = test.periods
    pu = float(np.mean([p.length for p in ps]))
    length = test.end - test.start
    dur = min(length, 30 * pu)
    relay = _replay_relay(rec, test, model)
    meas = {
        "period": pu,
        "amplitude": float(estimates["a"].value) if "a" in estimates else math.nan,
        "duty": float(np.mean([p.duty for p in ps])),
    }
    noise = _logged_noise(rec, test, ts)
    t_r, u_r, y_r = _loop(plant, model, relay, test, dur, ts)
    compared, n_cmp, sw = "settled cycle", None, None
    try:
        got = _cycle_stats(t_r, u_r, y_r, 0.5 * dur, noise)
    except ValueError:
        # (from rest: the log's first periods are a replay's only with its baseline)
        if not test.has_baseline or model is None or model.structure not in _fit.STRUCTURES:
            raise
        logged, first_high = _logged_switches(test)
        t_r, u_r, y_r = _loop(plant, model, relay, test, length + ts, ts, first_high)
        got, m2, sw, n_cmp = _against_log(test, t_r, u_r, y_r, logged, noise)
        meas.update(m2)
        compared = "logged periods"
    rel = {k: _num((got[k] - meas[k]) / meas[k]) if meas[k] else None for k in meas}
    # the measured amplitude is a mean over the test's periods, each with the noise's spread
    amp_sd = got["amplitude_sd"] / math.sqrt(len(ps)) / got["amplitude"] if got["amplitude"] else 0
    return Replay(
        measured=Oscillation(*(_num(meas[k]) for k in ("period", "amplitude", "duty"))),
        replayed=Oscillation(*(_num(got[k]) for k in ("period", "amplitude", "duty"))),
        rel_error=Oscillation(rel["period"], rel["amplitude"], rel["duty"]),
        scan_time_s=ts,
        scan_source=scan_source,
        compared=compared,
        n_periods=n_cmp,
        switch_rel_error=_num(sw),
        amplitude_rel_sd=_num(amp_sd) or None,
    )
