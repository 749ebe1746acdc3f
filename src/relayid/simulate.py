"""Relay-feedback loop simulator: a known plant under a (biased) relay, as a controller sees it.

The plant ``y = y0 + K e^{-Ds} N(s)/D(s) [f(u) - f(u0)]`` (``f`` an optional static input
nonlinearity: a Hammerstein model) is discretised *exactly* for a zero-order-hold input at the
controller's scan time ``Ts``, dead time included: with ``D = d Ts + theta`` (``0 <= theta < Ts``)
the input over one scan is the held value ``v[k-d-1]`` for ``theta`` seconds, then ``v[k-d]``::

    x[k+1] = Phi x[k] + Gamma_a v[k-d-1] + Gamma_b v[k-d]
    Phi = e^{A Ts},  Gamma_b = int_0^{Ts-theta} e^{A r} dr B,
    Gamma_a = e^{A (Ts-theta)} int_0^{theta} e^{A r} dr B

so a simulated log equals the continuous plant sampled at the scan instants (no Euler error).

The relay is a digital controller: at each scan it reads ``y_m = y + noise`` and sets
``e = ysp - y_m`` (``action=+1``; ``action=-1`` gives ``e = y_m - ysp`` for a negative-gain
process).  With hysteresis ``eps`` it switches to ``u0 + delta_o + h`` when ``e > delta_i + eps``
and to ``u0 + delta_o - h`` when ``e < delta_i - eps`` (the paper's convention: ``u = +h`` when
``e > delta_i``).  A test may hold several phases with different relay settings (the two-step
procedure of Shen, Wu & Yu: ideal, output-biased, then input-biased).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .plant import Plant
from .records import relay_kind_of

__all__ = ["Relay", "Phase", "Simulation", "simulate", "discretize"]


@dataclass(frozen=True)
class Relay:
    """Relay settings.

    Parameters
    ----------
    h : float
        Relay height [u units]: the output is ``u0 + delta_o +- h``.
    delta_i : float
        Input bias [y units]: the switching level of ``e``.
    delta_o : float
        Output bias [u units].
    hysteresis : float
        Half-width ``eps`` of the hysteresis band [y units]: switch up above ``delta_i + eps``,
        down below ``delta_i - eps``.
    """

    h: float = 1.0
    delta_i: float = 0.0
    delta_o: float = 0.0
    hysteresis: float = 0.0

    @property
    def kind(self) -> str:
        return relay_kind_of(self.delta_i != 0.0, self.delta_o != 0.0)


@dataclass(frozen=True)
class Phase:
    """A relay phase of ``duration`` seconds [s]."""

    relay: Relay
    duration: float


@dataclass(frozen=True)
class Simulation:
    """A simulated recording.  All arrays share the time base ``t`` [s]."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray  # measured (with noise)
    y_true: np.ndarray  # noise-free plant output
    sp: np.ndarray
    plant: Plant
    phases: tuple[Phase, ...]
    u0: float
    y0: float
    scan_time: float
    test_start: float  # [s]
    test_end: float  # [s]
    meta: Mapping[str, object] = field(default_factory=dict)

    def series(
        self, names: Mapping[str, str] | None = None, *, with_sp: bool = True
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``{name: (t, values)}`` for the writers in :mod:`relayid.io.writers`."""
        n = {"u": "u", "y": "y", "sp": "sp", **(names or {})}
        out = {n["u"]: (self.t, self.u), n["y"]: (self.t, self.y)}
        if with_sp:
            out[n["sp"]] = (self.t, self.sp)
        return out


def discretize(
    plant: Plant, Ts: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, int, bool]:
    """Exact ZOH discretisation with fractional delay.

    Returns ``(Phi, Gamma_a, Gamma_b, C, Dd, gain, d, frac)``: ``d`` whole scans of delay and
    ``frac`` whether a fractional part ``theta > 0`` exists (then ``Gamma_a`` is non-zero).
    """
    from scipy.linalg import expm
    from scipy.signal import tf2ss

    A, B, C, Dd = tf2ss(np.asarray(plant.num) * plant.gain, plant.den)
    n = A.shape[0]
    d = int(math.floor(plant.delay / Ts + 1e-9))
    theta = plant.delay - d * Ts
    if theta < 1e-9 * Ts:
        theta = 0.0

    def psi(tau: float) -> tuple[np.ndarray, np.ndarray]:
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n:] = B
        E = expm(M * tau)
        return E[:n, :n], E[:n, n:]

    Phi, _ = psi(Ts)
    if n == 0:
        Phi = np.zeros((0, 0))
        Ga = Gb = np.zeros((0, 1))
    else:
        E1, Gb = psi(Ts - theta)
        _, P0 = psi(theta)
        Ga = E1 @ P0
    return Phi, Ga[:, 0], Gb[:, 0], C[0], Dd.reshape(-1), plant.gain, d, theta > 0


def simulate(
    plant: Plant,
    relay: Relay | Sequence[Phase],
    *,
    duration: float | None = None,
    scan_time: float = 0.01,
    u0: float = 0.0,
    y0: float = 0.0,
    pre_time: float = 0.0,
    post_time: float = 0.0,
    noise_std: float = 0.0,
    test_noise_std: float | None = None,
    normal_pi: tuple[float, float] | None = None,
    seed: int | None = 0,
    action: int = 1,
    input_nonlinearity: Callable[[np.ndarray], np.ndarray] | None = None,
    output_disturbance: Callable[[np.ndarray], np.ndarray] | None = None,
    record_every: int = 1,
) -> Simulation:
    """Simulate a relay-feedback test on ``plant``.

    Parameters
    ----------
    plant : Plant
    relay : Relay or sequence of Phase
        One relay for ``duration`` seconds, or phases run one after the other.
    duration : float [s]
        Length of the relay test when ``relay`` is a single :class:`Relay`.
    scan_time : float [s]
        Controller scan (sample) time ``Ts``.
    u0, y0 : float
        Steady operating point before the test (``ysp = y0`` during the test).
    pre_time, post_time : float [s]
        Steady operation before the test (u held at ``u0``), and time after it with ``u`` back
        at ``u0`` (the plant settles back).
    noise_std : float [y units]
        Standard deviation of Gaussian measurement noise on ``y`` (seeded by ``seed``); the relay
        sees the noisy measurement.
    test_noise_std : float or None [y units]
        Noise during the relay phases when it differs from ``noise_std`` (None: the same).
    normal_pi : (Kc, Ti) or None
        Normal operation before and after the test under a PI controller (gain ``Kc`` [u/y],
        integral time ``Ti`` [s], setpoint ``y0``) acting on the noisy measurement, instead of
        ``u`` held at ``u0``.
    action : +1 or -1
        +1: ``e = ysp - y`` (process with positive gain); -1: ``e = y - ysp``.
    input_nonlinearity : callable or None
        Static ``f(u)`` ahead of the linear plant (Hammerstein).
    output_disturbance : callable or None
        ``d(t)`` [y units] added to the plant output (a load change or drift the relay sees);
        ``t`` is an array of times [s].
    record_every : int
        Keep every n-th scan in the recording (a slower logger).
    """
    phases = _phase_list(relay, duration)
    if scan_time <= 0:
        raise ValueError("scan_time must be > 0")
    loop = _Loop(plant, phases, float(scan_time), u0, y0, pre_time, post_time, input_nonlinearity)
    noise = loop.noise(noise_std, test_noise_std, seed)
    u, yt = loop.run(noise, action, normal_pi, output_disturbance)
    return loop.recorded(
        u, yt, noise, record_every, {"noise_std": noise_std, "seed": seed, "action": action}
    )


def _phase_list(relay: Relay | Sequence[Phase], duration: float | None) -> tuple[Phase, ...]:
    """The phases of the test: one relay for ``duration`` seconds, or the phases given."""
    if isinstance(relay, Relay):
        if duration is None:
            raise ValueError("duration is required with a single relay")
        return (Phase(relay, float(duration)),)
    return tuple(relay)


class _Loop:
    """One simulation's discretised plant and scans: ``n_pre`` before the test, ``n_test`` in
    its phases, ``n_post`` after it (``N`` in all), run scan by scan by :meth:`run`."""

    def __init__(
        self,
        plant: Plant,
        phases: tuple[Phase, ...],
        Ts: float,
        u0: float,
        y0: float,
        pre_time: float,
        post_time: float,
        input_nonlinearity: Callable[[np.ndarray], np.ndarray] | None,
    ) -> None:
        self.plant, self.phases, self.Ts = plant, phases, Ts
        self.u0, self.y0 = u0, y0
        self.f = input_nonlinearity or (lambda x: x)
        self.f0 = float(np.asarray(self.f(np.asarray(u0, float))))
        self.Phi, self.Ga, self.Gb, self.C, self.Dd, _gain, self.d, self.frac = discretize(
            plant, Ts
        )
        self.n_pre = int(round(pre_time / Ts))
        self.n_test = sum(int(round(p.duration / Ts)) for p in phases)
        self.n_post = int(round(post_time / Ts))
        self.N = self.n_pre + self.n_test + self.n_post

    def noise(self, noise_std: float, test_noise_std: float | None, seed: int | None) -> np.ndarray:
        """The measurement noise of every scan [y] (``test_noise_std`` in the relay phases)."""
        rng = np.random.default_rng(seed)
        noise = rng.normal(0.0, 1.0, self.N)
        scale = np.full(self.N, float(noise_std))
        if test_noise_std is not None:
            scale[self.n_pre : self.n_pre + self.n_test] = test_noise_std
        noise *= scale
        return noise

    def phase_of(self) -> np.ndarray:
        """The index of the phase of every scan of the test."""
        phase_of = np.empty(self.n_test, dtype=np.int64)
        k0 = self.n_pre
        for i, p in enumerate(self.phases):
            m = int(round(p.duration / self.Ts))
            phase_of[k0 - self.n_pre : k0 - self.n_pre + m] = i
            k0 += m
        return phase_of

    def run(
        self,
        noise: np.ndarray,
        action: int,
        normal_pi: tuple[float, float] | None,
        output_disturbance: Callable[[np.ndarray], np.ndarray] | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(u, y_true)`` of every scan: the relay (or the PI controller of normal operation)
        on the noisy measurement, the plant advanced exactly over each scan."""
        # (locals: the loop runs once per scan)
        N, n_pre, n_test, Ts = self.N, self.n_pre, self.n_test, self.Ts
        u0, y0, f, f0, phases = self.u0, self.y0, self.f, self.f0, self.phases
        Phi, Ga, Gb, C, Dd, d, frac = self.Phi, self.Ga, self.Gb, self.C, self.Dd, self.d, self.frac
        u = np.full(N, float(u0))
        v = np.zeros(N)  # f(u) - f(u0), the input of the linear part
        yt = np.full(N, float(y0))
        x = np.zeros(Phi.shape[0])
        feed = float(Dd[0]) if Dd.size else 0.0
        phase_of = self.phase_of()

        high = False
        first = True
        # Before the test the plant is at rest (x = 0): y = y0 exactly, nothing to integrate --
        # unless a PI controller runs normal operation (then the loop starts at k = 0).
        e_prev = 0.0
        dist = (
            np.asarray(output_disturbance(np.arange(N) * Ts), float)
            if output_disturbance is not None
            else np.zeros(N)
        )
        start = 0 if (normal_pi or output_disturbance is not None) else n_pre
        for k in range(start, N):
            ia, ib = k - d - 1, k - d
            va = v[ia] if ia >= 0 else 0.0
            # the measurement at t_k sees the input held just before t_k (no algebraic loop)
            vb = v[ib] if 0 <= ib < k else (v[k - 1] if ib == k and k > 0 else 0.0)
            yk = (float(C @ x) if x.size else 0.0) + feed * (va if frac else vb) + y0 + dist[k]
            yt[k] = yk
            if n_pre <= k < n_pre + n_test:
                r = phases[int(phase_of[k - n_pre])].relay
                e = action * (y0 - (yk + noise[k]))
                if first:
                    high = e > r.delta_i + r.hysteresis
                    first = False
                elif high and e < r.delta_i - r.hysteresis:
                    high = False
                elif not high and e > r.delta_i + r.hysteresis:
                    high = True
                u[k] = u0 + r.delta_o + (r.h if high else -r.h)
                v[k] = float(np.asarray(f(np.asarray(u[k])))) - f0
            elif normal_pi is not None:  # velocity-form PI on the noisy measurement
                kc, ti = normal_pi
                e = action * (y0 - (yk + noise[k]))
                prev = u[k - 1] if k > 0 and (k - 1 < n_pre or k - 1 >= n_pre + n_test) else u0
                u[k] = prev + kc * (e - e_prev) + kc * Ts / ti * e
                e_prev = e
                v[k] = float(np.asarray(f(np.asarray(u[k])))) - f0
            # else: u stays at u0 and v at 0
            if x.size:  # advance over [t_k, t_k+1): v[k-d-1] for theta seconds, then v[k-d]
                x = Phi @ x + Ga * va + Gb * (v[ib] if ib >= 0 else 0.0)
        return u, yt

    def recorded(
        self,
        u: np.ndarray,
        yt: np.ndarray,
        noise: np.ndarray,
        record_every: int,
        meta: Mapping[str, object],
    ) -> Simulation:
        """The Simulation: every ``record_every``-th scan of the loop, ``y`` with its noise."""
        t = np.arange(self.N) * self.Ts
        y = yt + noise
        sp = np.full(self.N, float(self.y0))
        sl = slice(None, None, max(1, int(record_every)))
        return Simulation(
            t=t[sl],
            u=u[sl],
            y=y[sl],
            y_true=yt[sl],
            sp=sp[sl],
            plant=self.plant,
            phases=self.phases,
            u0=float(self.u0),
            y0=float(self.y0),
            scan_time=self.Ts,
            test_start=self.n_pre * self.Ts,
            test_end=(self.n_pre + self.n_test) * self.Ts,
            meta=meta,
        )


def relay_loop(
    structure: str,
    params: Sequence[float],
    relay: Relay,
    *,
    duration: float,
    scan_time: float,
    u0: float = 0.0,
    y0: float = 0.0,
    action: int = 1,
    first_high: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, u, y)`` of the noise-free relay loop on a model structure (``fopdt``, ``sopdt``,
    ``ipdt``, ``foipdt`` with the parameter vector of :data:`relayid.fit.STRUCTURES`): the same
    scans, switches and outputs as :func:`simulate` from rest, computed a half-cycle at a time.
    Between two switches ``u`` is held, so ``y`` at the scans up to the next switch is the
    exact response to the switches so far (:func:`relayid.fit.event_response`), one vectorised
    evaluation per half-cycle instead of one Python step per scan (the replay of a model:
    30 periods of 250 scans took 0.12 s, now a few ms).  ``first_high``: the relay's level at
    the step into the test (a log's own first level); None: as ``simulate`` decides it (the
    first scan sees the plant at rest, ``e = 0``)."""
    from ._numerics.lti import event_response

    Ts = float(scan_time)
    N = int(round(duration / Ts))
    t = np.arange(N) * Ts
    u = np.full(N, float(u0))
    if N == 0:
        return t, u, np.zeros(0)
    x = np.asarray(params, float)
    lo, hi = relay.delta_i - relay.hysteresis, relay.delta_i + relay.hysteresis
    # the first scan sees the plant at rest (y = y0, e = 0)
    high = bool(0.0 > hi) if first_high is None else bool(first_high)
    ks = [0]  # the scans u switches at (the first: the step into the test)
    ev_dv = [relay.delta_o + (relay.h if high else -relay.h)]
    span = 64
    while ks[-1] + 1 < N:
        k = ks[-1]
        stop = min(N, k + 1 + span)
        yk = y0 + event_response(structure, x, t[ks], np.asarray(ev_dv), t[k + 1 : stop])
        e = action * (y0 - yk)
        flip = np.nonzero(e < lo if high else e > hi)[0]
        if not flip.size:
            if stop == N:
                break
            span *= 2  # no switch yet: look further ahead
            continue
        ks.append(k + 1 + int(flip[0]))
        high = not high
        ev_dv.append(2.0 * relay.h if high else -2.0 * relay.h)
        span = max(64, 2 * (ks[-1] - k))
    levels = u0 + np.cumsum(ev_dv)
    u[:] = np.repeat(levels, np.diff(np.r_[ks, N]))
    y = y0 + event_response(structure, x, t[ks], np.asarray(ev_dv), t)
    return t, u, y
