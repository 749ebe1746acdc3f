"""The joint output-error fit of the model and every reconstructed relay switch instant (coarse
logs): the sparse least-squares problem, the model's covariance with the instants eliminated
(Schur complement) and the instants' own (:class:`InstantCovariance`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._numerics.lti import EventInput, _names, event_response, event_response_jac
from ..errors import FitError
from ..records import ModelFit
from .held import _forward_difference, _oe_quality
from .oe_data import OutputErrorData
from .structures import step_and_impulse
from .uncertainty import _fitted, _lag1_inflation, _uncertainty


@dataclass(frozen=True)
class InstantCovariance:
    """The covariance of the switch instants of a joint fit (model parameters eliminated):
    ``s2 (C^-1 + C^-1 B' Si B C^-1)`` with ``C`` the instants' block of the normal matrix,
    ``B`` the parameters' cross block and ``Si`` the inverse Schur complement; kept factored,
    so that a linear combination costs one sparse solve."""

    lu: Any  # scipy.sparse.linalg.SuperLU of C
    cib: np.ndarray  # C^-1 B'  (m x p)
    si: np.ndarray  # Si  (p x p)
    s2: float  # residual variance [y^2, in the fit's scaled units]
    #: the prior's weight of each instant, ``prior_w^2`` [y^2/s^2] (its row's in ``C``)
    prior_w2: np.ndarray | None = None
    #: each instant's direction (+1 rising, -1 falling: the sign of its change of u)
    direction: np.ndarray | None = None
    #: each instant's fitted shift from its reconstructed crossing [s]
    shift: np.ndarray | None = None
    #: the noise of ``y`` over the slope of the model's ``y`` at each instant [s]: what the
    #: noise does to a crossing's time
    noise_time: np.ndarray | None = None
    #: each instant's reconstructed crossing's time from the start and to the end of its log
    #: interval (the bracket it was found in) [s], ``(m, 2)``
    bracket_gaps: np.ndarray | None = None

    def var(self, g: np.ndarray) -> float:
        """The variance of ``g . s`` [s^2 g^2]."""
        g = np.asarray(g, float)
        w = self.cib.T @ g
        return float(self.s2 * (g @ self.lu.solve(g) + w @ self.si @ w))

    def solve(self, g: np.ndarray) -> np.ndarray:
        """``(H^-1)_ss g``: the instants' block of the inverse normal matrix applied to ``g``."""
        g = np.asarray(g, float)
        out: np.ndarray = self.lu.solve(g) + self.cib @ (self.si @ (self.cib.T @ g))
        return out

    def crossing_parts(self, g: np.ndarray) -> tuple[float, float, float]:
        """The variance of ``g . s`` [s^2 g^2] with the crossings' errors as they are, by part:
        the fit's (:meth:`var`), the crossings' scatter beyond the prior's, and their error
        common to one direction.

        The prior ties each instant to its crossing as if the crossings' errors were
        independent, of standard deviation ``sqrt(s2 / prior_w2)``.  Their errors are
        ``e_j + c_dir``: a scatter ``e_j`` (measured here by the spread of the fitted shifts
        within each direction; its part counted where it exceeds the prior's) and an error
        ``c_dir`` shared by every crossing of a direction.  Its part that varies from test to
        test is the error of the direction's switching level: every crossing is found where
        ``y`` crosses one level estimated from the noisy brackets of all switches of the
        direction (:func:`relayid.switching.bracket_level`), so its error ``dL`` moves them
        all by ``dL / |dy/dt|``; ``dL``'s standard deviation is that estimator's
        (:func:`level_sd`, from where the crossings lie in their brackets, in noise times),
        independent between the directions.  On top, an early bias (the relay switched on a
        noisy ``e``) of :data:`CROSSING_COMMON` times the time the noise of ``y`` moves a
        crossing by (``noise_time``, its median over the direction), the same factor for
        both directions.  A shift of every switch alike
        moves the periods' windows with them and leaves ``Kp``: only the rising switches'
        shift against the falling ones' counts, so where the two directions' slopes are
        alike (a small input bias) the bias cancels.  The estimate moves
        with the prior's centres by ``(H^-1)_ss W``, so (the sandwich of the misspecified prior)
        ``Var = s2 g'H^-1 g + q' W (Sigma_x - s2 W^-1) W q``, ``q = (H^-1)_ss g``.
        ``(var, 0, 0)`` without the prior's weights."""
        base = self.var(g)
        if self.prior_w2 is None or self.direction is None or self.shift is None:
            return base, 0.0, 0.0
        wq = self.prior_w2 * self.solve(g)
        scatter = 0.0
        pull, v_r, nt = {}, {}, {}
        for d in (1, -1):
            sel = self.direction == d
            if not np.any(sel):
                return base, scatter, 0.0
            assumed = self.s2 / self.prior_w2[sel]  # [s^2]
            sh = self.shift[sel]
            spread = float(np.var(sh, ddof=1)) if sh.size > 2 else 0.0
            scatter += float(np.sum(wq[sel] ** 2 * (np.maximum(spread, assumed) - assumed)))
            pull[d] = float(np.sum(wq[sel]))  # what the direction's common shift moves g.s by
            nt[d] = 0.0 if self.noise_time is None else float(np.median(self.noise_time[sel]))
            v_r[d] = self._level_var(sel)
        # a shift of every switch alike moves the windows with them (Kp unchanged): only the
        # rising switches' shift against the falling ones' counts, ``(c_up - c_dn) dW / 2``
        dw = 0.5 * (pull[1] - pull[-1])
        bias = CROSSING_COMMON * min(abs(nt[1] - nt[-1]), 1e150) * dw
        return base, scatter, (v_r[1] + v_r[-1]) * dw**2 + bias**2

    def _level_var(self, sel: np.ndarray) -> float:
        """The variance [s^2] of the crossings' common time error from the error of their
        direction's switching level (the ``sel`` instants'), in their median noise time."""
        if self.bracket_gaps is None or self.noise_time is None:
            return 0.0
        nt = self.noise_time[sel]
        if not np.all(nt > 0):
            return 0.0
        gaps = np.clip(self.bracket_gaps[sel], 0.0, None) / nt[:, None]
        return (level_sd(gaps[:, 0], gaps[:, 1]) * float(np.median(nt))) ** 2


#: the early bias of the reconstructed crossings of one direction
#: (:meth:`InstantCovariance.crossing_parts`), in times the time the noise of y moves a
#: crossing by (one factor for both directions).  Measured against the simulated switches of
#: the coverage_stored grid: each direction's mean crossing error was 0.34-0.90 of the
#: crossings' scatter early; set on the standardised Kp errors of the FOPDT every 10th scan at
#: N/S 2 % (bias 0.05 h and 0.25 h) and every 5th at N/S 5 % (bias 0.25 h): see docs/method.md
CROSSING_COMMON = 1.0

#: draws of the simulation of the switching level's estimator (:func:`level_sd`)
LEVEL_DRAWS = 2000


def level_sd(before: np.ndarray, after: np.ndarray) -> float:
    """The standard deviation, in noise standard deviations of ``y``, of the switching level
    that :func:`relayid.switching.bracket_level` estimates from the brackets of one
    direction, their crossings ``before`` and ``after`` noise times from the brackets' ends
    (the time from the end over ``sigma_y / |de/dt|``).

    Each bracket's ends are samples of ``y``: ``e`` at them is the level minus (plus) the
    slope times the time from the end to the crossing, plus the noise ``sigma_y``; the
    estimate is the middle of the brackets' intersection, or the median of their midpoints
    when the noise leaves it empty.  Its spread is that of extremes over the brackets, not
    ``1/sqrt(n)`` of one, and depends on where the crossings fall in their brackets (the
    log's phases against the relay's: spread evenly by a period the log interval does not
    divide, or all alike by one it does).  By simulation of the noise at the brackets' ends,
    the crossings where they were reconstructed; seeded: the same inputs give the same
    value."""
    before, after = np.asarray(before, float), np.asarray(after, float)
    n = before.size
    if n < 1 or not (np.all(np.isfinite(before)) and np.all(np.isfinite(after))):
        return 0.0
    rng = np.random.default_rng(20261225)
    lo = -before + rng.standard_normal((LEVEL_DRAWS, n))
    hi = after + rng.standard_normal((LEVEL_DRAWS, n))
    top, bottom = lo.max(axis=1), hi.min(axis=1)
    est = np.where(top <= bottom, 0.5 * (top + bottom), np.median(0.5 * (lo + hi), axis=1))
    return float(np.std(est))


def _fit_with_instants(
    structure: str,
    data: OutputErrorData,
    start: Mapping[str, float],
    *,
    gain_unit: str,
    resolution: float,
    max_nfev: int,
    fit_offset: bool,
    y0_stderr: float | None,
    noise_std: float,
) -> ModelFit:
    """The output-error fit with every reconstructed switch instant a parameter too.

    A switch reconstructed from a coarse log is placed to within the interpolation of ``y``
    and the controller's (unknown) scan; the plant saw it where it was, and ``y`` after it
    carries that: ``y(t) = sum_j dv_j S(t - s_j - D)``, ``dy/ds_j = -dv_j g(t - s_j - D)``.
    The instants ``s_j`` are fitted together with the model, each inside its log interval and
    tied to its reconstructed value by a prior of a tenth of the interval over ``y``'s
    resolution (``max(noise_std, resolution)``): a clean ``y`` moves them to its response, a
    noisy one leaves them near the crossing.  The Jacobian is sparse (each instant acts on the
    samples after it, up to ten time constants), and the instants' block of the normal matrix
    banded (:func:`_solve_joint`).  The
    model's covariance is that of the parameters with the instants eliminated (the Schur
    complement).  The instants are not counted in ``n_params`` (the same for every
    structure).
    """
    P = _JointFit(structure, data, start, fit_offset, max(noise_std, resolution))
    npar, m, no, n, scale = P.npar, P.m, P.no, data.n, data.scale
    try:
        res = _solve_joint(P, min(max_nfev, 60))
    except (ValueError, np.linalg.LinAlgError) as err:
        raise FitError(f"{structure.upper()} (output-error): {err}") from None
    if not np.all(np.isfinite(res.x)):
        raise FitError(f"{structure.upper()} (output-error): the optimiser did not converge")
    z = res.x
    ry = res.fun[:n]  # the weighted residuals of y (the prior rows follow)
    ssr = float(np.sum(ry**2)) * scale**2
    # covariance of the model parameters (and offset) with the instants eliminated
    p = npar + no
    y0_se = y0_stderr if y0_stderr and not fit_offset else None
    cov, icov = _eliminated_covariance(res.jac, ry, ssr, scale, npar, m, no, P.sw, y0_se)
    if icov is not None:
        icov = replace(
            icov,
            prior_w2=np.broadcast_to(P.prior_w, (m,)) ** 2,
            direction=np.sign(P.dv_m),
            shift=np.array(z[npar : npar + m]),
            noise_time=_noise_time(structure, z, P, max(noise_std, resolution)),
            bracket_gaps=np.c_[P.base - P.ev.lo, P.ev.hi - P.base],
        )
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) if cov is not None else np.full(p, math.nan)
    quality = _oe_quality(ssr, n, p, scale, resolution, int(res.nfev), bool(res.status > 0))
    if data.weight is not None:
        quality["weighting"] = "time span of each sample of y"
    shift = z[npar : npar + m]
    quality.update(
        instants_fitted=m,
        instants_nfev=int(res.nfev),
        instant_shift_rms_s=float(np.sqrt(np.mean(shift**2))) if m else 0.0,
        instant_shift_max_s=float(np.max(np.abs(shift))) if m else 0.0,
    )
    if fit_offset:
        quality["y_offset"] = float(z[npar + m])
        quality["y_offset_stderr"] = float(sd[npar])
    unc = _uncertainty(structure, z[:npar], cov, n - p)
    fitted = _fitted(structure, "output-error", z[:npar], unc, quality, gain_unit)
    return replace(fitted, instants=P.times(z)[P.mov], instants_cov=icov)


def _noise_time(structure: str, z: np.ndarray, P: _JointFit, sig_y: float) -> np.ndarray:
    """``sig_y / |dy/dt|`` at each movable instant of the joint fit ``P`` at ``z`` [s]: the
    model's ``y`` (driven by every change of ``u`` before it) is what the relay compared with
    its level, and a noise ``sig_y`` moves the time it crosses by this much."""
    ev, x = P.ev, z[: P.npar]
    t_all = P.times(z)
    age = t_all[P.mov][:, None] - t_all[None, :] - max(float(x[-1]), 0.0)
    _S, g = step_and_impulse(structure, x, age.ravel())
    slope = np.abs((g.reshape(age.shape) * ev.dv[None, :]).sum(axis=1))
    out: np.ndarray = sig_y / np.maximum(slope, 1e-300)
    return out


def _solve_joint(P: _JointFit, max_nfev: int) -> Any:
    """The joint least-squares problem by ``scipy.optimize.least_squares`` (trust-region
    reflective): the Jacobian sparse (the model's columns dense, each instant's a short run of
    the rows after it), the steps by LSMR on it, or with at most :data:`DENSE_JOINT` columns
    by the exact solver (an SVD each step, ``n (p + m)^2``) on its dense form."""
    from scipy.optimize import least_squares

    dense = P.npar + P.m + P.no <= DENSE_JOINT
    return least_squares(
        P.resid,
        P.z0,
        jac=(lambda z: P.jacobian(z, dense=True)) if dense else P.jacobian,
        method="trf",
        tr_solver="exact" if dense else "lsmr",
        bounds=(P.lo, P.hi),
        x_scale=P.x_scale,
        ftol=1e-9,
        xtol=1e-9,
        gtol=1e-9,
        max_nfev=max_nfev,
    )


#: a joint fit with at most this many parameters is solved on its dense Jacobian: on
#: ``bench_field_cost.py`` (2026-12-25, a load of 25 on 2 cores) a joint fit of 115 switches
#: took 0.78 s dense and one of 232 switches 0.21 s by LSMR; at 40 switches (a 20-period test,
#: ``bench_per_test.py``) the two took 0.10 / 0.07 s (FOPDT) and 0.14 / 0.16 s (SOPDT)
DENSE_JOINT = 48


class _JointFit:
    """The least-squares problem of :func:`_fit_with_instants`: the parameters ``z`` are the
    model's, the movable instants' shifts from their reconstructed values [s] (each inside its
    log interval, with a prior of a tenth of the interval over ``y``'s resolution ``sig_y``
    [y]) and, with ``fit_offset``, an offset of ``y``."""

    def __init__(
        self,
        structure: str,
        data: OutputErrorData,
        start: Mapping[str, float],
        fit_offset: bool,
        sig_y: float,
    ) -> None:
        ev = data.events
        assert ev is not None and ev.movable is not None
        assert ev.lo is not None and ev.hi is not None
        self.structure, self.data, self.ev = structure, data, ev
        names = _names(structure)
        self.npar = npar = len(names)
        self.mov = mov = ev.movable
        self.m = m = int(mov.size)
        self.no = no = 1 if fit_offset else 0
        self.fit_offset = fit_offset
        x0 = np.array([float(start[k]) for k in names])
        span = float(data.ty[-1] - data.t0)
        lo_p = np.array([-np.inf] + [0.0] * (npar - 1))
        hi_p = np.array([np.inf] * (npar - 1) + [span])
        x0 = np.clip(x0, lo_p, hi_p)
        self.base = base = ev.t[mov]
        s_lo, s_hi = _ordered_intervals(ev)
        self.lo = np.r_[lo_p, s_lo - base, [-np.inf] * no]
        self.hi = np.r_[hi_p, s_hi - base, [np.inf] * no]
        self.z0 = np.r_[x0, np.zeros(m), [0.0] * no]
        scale = data.scale
        n = data.n
        self.sw = np.sqrt(data.weight) if data.weight is not None else np.ones(n)
        sig_y = max(sig_y, 1e-12 * scale)
        sig_p = np.maximum(0.1 * (ev.hi - ev.lo), 1e-9)
        self.prior_w = sig_y / sig_p  # prior rows in units of y's resolution
        self.dv_m = ev.dv[mov]
        self.x_scale = np.r_[
            np.abs(x0) + 1e-3 * float(np.abs(x0).max()), sig_p, [0.01 * scale] * no
        ]
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # (z, the model's Jacobian)

    def times(self, z: np.ndarray) -> np.ndarray:
        t = self.ev.t.copy()
        t[self.mov] = self.base + z[self.npar : self.npar + self.m]
        out_: np.ndarray = t
        return out_

    def y_resid(self, z: np.ndarray) -> np.ndarray:
        d, npar = self.data, self.npar
        t = self.times(z)
        # the model's Jacobian kept with the residuals (event_response_jac's y is
        # event_response's to the bit): the solver asks for it where it evaluated them last
        got = event_response_jac(self.structure, z[:npar], t, self.ev.dv, d.ty)
        self._last = None if got is None else (np.array(z), got[1])
        y = event_response(self.structure, z[:npar], t, self.ev.dv, d.ty) if got is None else got[0]
        r = y - d.y
        if self.fit_offset:
            r = r + z[npar + self.m]
        out: np.ndarray = r * self.sw / d.scale
        return out

    def resid(self, z: np.ndarray) -> np.ndarray:
        npar, m = self.npar, self.m
        out_: np.ndarray = np.r_[
            self.y_resid(z), self.prior_w * z[npar : npar + m] / self.data.scale
        ]
        return out_

    def jacobian(self, z: np.ndarray, dense: bool = False) -> Any:
        """The Jacobian (sparse CSR, or with ``dense`` an array; columns the model's, the
        instants', the offset's): the model's (and the offset's) columns over the rows of
        ``y``, each instant's on the samples up to ten time constants after it and its own
        row of the prior."""
        from scipy import sparse

        d, npar, m, no, sw, scale = self.data, self.npar, self.m, self.no, self.sw, self.data.scale
        n = d.n
        last = self._last
        if last is not None and np.array_equal(last[0], z):
            got: Any = (None, last[1])
        else:
            got = event_response_jac(self.structure, z[:npar], self.times(z), self.ev.dv, d.ty)
        if got is not None:
            Jp = got[1] * (sw / scale)[:, None]
        else:
            rest = z[npar:]
            Jp = _forward_difference(
                lambda p: self.y_resid(np.r_[p, rest]), z[:npar], self.hi[:npar]
            )
        # instants: -dv_j g(t - s_j - D) on the samples up to ten time constants after
        rows, colj, g = _instant_columns(
            self.structure, z[:npar], self.base + z[npar : npar + m], d
        )
        vals = -self.dv_m[colj] * g * sw[rows] / scale
        k = np.arange(m)
        if dense:
            J = np.zeros((n + m, npar + m + no))
            J[:n, :npar] = Jp
            if no:
                J[:n, npar + m] = sw / scale
            J[rows, npar + colj] = vals
            J[n + k, npar + k] = self.prior_w / scale
            return J
        Js = sparse.csc_matrix(
            (np.r_[vals, self.prior_w / scale], (np.r_[rows, n + k], np.r_[colj, k])),
            shape=(n + m, m),
        )
        cols = [sparse.csc_matrix(np.vstack((Jp, np.zeros((m, npar))))), Js]
        if no:
            cols.append(sparse.csc_matrix(np.r_[sw / scale, np.zeros(m)][:, None]))
        return sparse.hstack(cols, format="csr")


def _ordered_intervals(ev: EventInput) -> tuple[np.ndarray, np.ndarray]:
    """The intervals ``[lo, hi]`` [s] the movable instants of ``ev`` may move in: their log
    intervals, each containing its reconstructed instant, cut where two neighbouring changes
    of ``u`` could pass each other (at the midpoint of the two, or at the one that is fixed).
    Switches that chatter lie closer than a log interval: moved past each other they would
    reorder ``u`` (and the decay between them, ``e^{-gap/tau}``, overflow)."""
    assert ev.movable is not None and ev.lo is not None and ev.hi is not None
    t = ev.t
    lo, hi = t.copy(), t.copy()  # the fixed changes stay where they are
    mov = ev.movable
    lo[mov] = np.minimum(ev.lo, t[mov])
    hi[mov] = np.maximum(ev.hi, t[mov])
    fixed = np.ones(t.size, bool)
    fixed[mov] = False
    cross = np.nonzero(hi[:-1] > lo[1:])[0]
    if cross.size:
        a, b = cross, cross + 1
        cut = np.where(fixed[a], t[a], np.where(fixed[b], t[b], 0.5 * (t[a] + t[b])))
        hi[a] = np.minimum(hi[a], cut)
        lo[b] = np.maximum(lo[b], cut)
    s_lo, s_hi = lo[mov], hi[mov]
    # (a bound pair must not be empty: an instant pinned between its neighbours keeps a
    # sliver of room, far below any decay's time scale)
    tiny = 1e-12 * np.maximum(np.abs(t[mov]), 1.0)
    s_hi = np.maximum(s_hi, s_lo + tiny)
    return s_lo, s_hi


def _instant_columns(
    structure: str, x: np.ndarray, s_j: np.ndarray, data: OutputErrorData
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nonzero entries of the instants' columns of the Jacobian before their factor
    ``-dv_j w / scale``: the impulse response ``g(t - s_j - D)`` of model ``x`` on the
    samples of ``y`` up to ten time constants after each instant ``s_j`` [s] (rows, columns,
    values)."""
    npar = x.size
    D = max(float(x[npar - 1]), 0.0)
    taus = [v for v in x[1 : npar - 1]]
    horizon = 10.0 * max(max(taus) if taus else 0.0, 1e-9)
    s = s_j + D
    a = np.searchsorted(data.ty, s, side="right")
    b = np.searchsorted(data.ty, s + horizon, side="right")
    cnt = b - a
    # the runs a[j] .. b[j] - 1 one after another: each position minus its run's offset
    rows = np.arange(int(cnt.sum())) + np.repeat(a - (np.cumsum(cnt) - cnt), cnt)
    colj = np.repeat(np.arange(s_j.size), cnt)
    _S, g = step_and_impulse(structure, x, data.ty[rows] - s[colj])
    return rows, colj, g


def _eliminated_covariance(
    jac: Any,
    ry: np.ndarray,
    ssr: float,
    scale: float,
    npar: int,
    m: int,
    no: int,
    sw: np.ndarray,
    y0_stderr: float | None,
) -> tuple[np.ndarray | None, InstantCovariance | None]:
    """The covariance of the model parameters (and offset) of a joint fit with its ``m``
    instants eliminated (the Schur complement of their block of the normal matrix; the
    residual variance inflated for lag-1 correlation), plus the effect of the baseline's
    ``y0_stderr`` (common to every residual), and the instants' own covariance; None for
    what a singular block leaves undefined."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    n = ry.size
    J = sparse.csr_matrix(jac) * scale
    keep = np.r_[np.arange(npar), np.arange(npar + m, npar + m + no)]
    Jp = J[:, keep].toarray()
    Ji = J[:, npar : npar + m].tocsc()
    A = Jp.T @ Jp
    B = (Ji.T @ Jp).T  # p x m
    C = (Ji.T @ Ji).tocsc()
    p = npar + no
    icov = None
    try:
        lu = splu(C)
        CiBt = lu.solve(np.ascontiguousarray(B.T))
        Sch = A - B @ CiBt
        s2 = ssr / max(n - p, 1) * _lag1_inflation(ry)
        Si = np.linalg.pinv(Sch)
        cov = Si * s2
        icov = InstantCovariance(lu, CiBt, Si, s2)
        if y0_stderr:
            ones = np.r_[sw, np.zeros(m)]
            gp = Jp.T @ ones - B @ lu.solve(np.ascontiguousarray(Ji.T @ ones))
            g = -Si @ gp
            cov = cov + float(y0_stderr) ** 2 * np.outer(g, g)
    except (RuntimeError, np.linalg.LinAlgError, ValueError):
        return None, icov
    return cov, icov
