"""The checks of a test's signals that give warnings only: ``u`` at or beyond its limits
(``u-saturated``), coarse or compressed logs, a trend across the settled periods
(``not-settled``), clipping and quantisation of ``y``."""

from __future__ import annotations

import math

import numpy as np

from ..estimate import PeriodValues
from ..records import Recording, RelayTest, Warning_
from ..sampling import value_step

PERCENT_UNITS = ("%", "percent", "pct", "% open")


def u_limits(
    rec: Recording, given: tuple[float | None, float | None]
) -> tuple[float | None, float | None]:
    """The range of ``u``: the user's, else 0-100 for a ``u`` in percent, else unknown."""
    if given != (None, None):
        return given
    unit = (rec.u.unit or "").strip().lower()
    return (0.0, 100.0) if unit in PERCENT_UNITS else (None, None)


def saturation(
    test: RelayTest, limits: tuple[float | None, float | None], unit: str | None
) -> list[Warning_]:
    """``u-saturated``: a relay level at or beyond a limit of ``u``.

    At the limit the actuator is pinned there (a valve fully open or shut): the plant may be
    saturated inside as well, and a level that the relay asked to go beyond is clipped, so the
    relay is not the one planned (``h``, ``delta_o`` are those of the recorded levels).  Beyond
    the limit the recorded ``u`` is a command the actuator cannot follow: the plant sees less
    than the log says and ``Kp``, ``Ku`` are biased.
    """
    out: list[Warning_] = []
    tol = 1e-3 * abs(test.u_high - test.u_low)
    u = f" {unit}" if unit else ""
    for name, level in (("high", test.u_high), ("low", test.u_low)):
        for side, lim in (("lower", limits[0]), ("upper", limits[1])):
            if lim is None:
                continue
            beyond = level < lim - tol if side == "lower" else level > lim + tol
            at = abs(level - lim) <= tol
            if beyond:
                out.append(
                    Warning_(
                        "u-saturated",
                        f"the {name} relay level {level:.6g}{u} is beyond the {side} limit of u "
                        f"({lim:.6g}{u}): the actuator cannot follow it, so the plant sees less "
                        "than the recorded u and Kp and Ku are biased",
                    )
                )
            elif at:
                out.append(
                    Warning_(
                        "u-saturated",
                        f"the {name} relay level {level:.6g}{u} sits at the {side} limit of u: "
                        "the actuator is pinned there (a relay step beyond it is clipped) and "
                        "the plant may saturate; move u0 or reduce h",
                    )
                )
    return out


def sampling_warnings(test: RelayTest) -> list[Warning_]:
    """``coarse-sampling``: a signal logged at more than a twentieth of the period;
    ``compressed-signal``: ``y`` exception-reported or compressed (linear between archived
    points only to within the archive's deviation)."""
    samp = test.sampling
    if samp is None or not test.periods:
        return []
    out: list[Warning_] = []
    pu = float(np.median([p.length for p in test.periods]))
    for role, sig in samp.signals.items():
        if sig.kind == "regular" and math.isfinite(sig.interval_s) and sig.interval_s > pu / 20:
            how = (
                "its switch instants were reconstructed from y"
                if role == "u" and test.switch_source == "reconstructed"
                else "y between its samples follows the identified model"
                if role == "y"
                else "its logged switches are taken as the instants"
            )
            out.append(
                Warning_(
                    "coarse-sampling",
                    f"{role} is logged every {sig.interval_s:.4g} s, {pu / sig.interval_s:.3g} "
                    f"samples a period (more than Pu/20): {how}",
                )
            )
    sy = samp.signals.get("y")
    if sy is not None and sy.kind in ("compressed", "mixed"):
        out.append(
            Warning_(
                "compressed-signal",
                f"y is {sy.kind} ({sy.n} archived points, mean interval {sy.mean_interval_s:.3g}"
                " s): read as linear between them, its noise within the archive's deviation "
                "is not in the log",
            )
        )
    return out


def _settling_warnings(pv: PeriodValues, n: int) -> list[Warning_]:
    """``not-settled``: a trend of the amplitude or period across the ``n`` settled periods."""
    out: list[Warning_] = []
    if n < 4:
        return out
    i = np.arange(n)
    for name, vals in (("amplitude", pv.half_p2p), ("period", pv.length)):
        slope = float(np.polyfit(i, vals, 1)[0])
        spread = float(np.std(vals, ddof=1))
        if abs(slope * (n - 1)) > max(4 * spread / math.sqrt(n), 0.01 * abs(np.mean(vals))):
            out.append(
                Warning_(
                    "not-settled",
                    f"the {name} still changes across the settled periods "
                    f"({slope * (n - 1):+.3g} from first to last)",
                )
            )
    return out


def _y_shape_warnings(rec: Recording, test: RelayTest, a: float) -> list[Warning_]:
    """``y-clipped`` and ``quantised-y``: clipping and quantisation of y over the settled
    periods (amplitude ``a``)."""
    # clipping and quantisation of y
    y = rec.y_logged
    regular_y = test.sampling is None or test.sampling.signals["y"].kind == "regular"
    out: list[Warning_] = []
    seg = y.window(test.periods[0].start, test.periods[-1].end).values
    if seg.size <= 20:
        return out
    span = float(np.ptp(seg))
    for side, v in (("top", float(np.max(seg))), ("bottom", float(np.min(seg)))):
        flat = np.abs(seg - v) <= 1e-9 * max(span, 1e-300)
        if flat.mean() > 0.02 and _longest_run(flat) >= 3:
            out.append(
                Warning_(
                    "y-clipped",
                    f"y sits at its {side} value {v:.6g} for {100 * flat.mean():.2g} "
                    "% of the test: saturation or clipping flattens the oscillation",
                )
            )
    q = value_step(seg) if regular_y else None  # compression steps are not rounding
    if q is not None and a > 0 and q > 1e-3 * a:
        out.append(
            Warning_(
                "quantised-y",
                f"y moves in steps of {q:.3g} ({a / q:.3g} steps per amplitude a): "
                "ADC or export rounding",
            )
        )
    return out


def _longest_run(mask: np.ndarray) -> int:
    best = cur = 0
    for v in mask:
        cur = cur + 1 if v else 0
        best = max(best, cur)
    return best
