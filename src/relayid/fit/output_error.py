"""Method ``"output-error"`` (issue 5): :func:`fit_output_error`, the model simulated on the logged
``u`` and fitted to the logged ``y``, with the switch instants held (:mod:`.held`) or fitted
jointly (:mod:`.instants`)."""

from __future__ import annotations

from collections.abc import Mapping

from ..records import ModelFit
from .held import _fit_output_error_held
from .instants import _fit_with_instants
from .oe_data import OutputErrorData


def fit_output_error(
    structure: str,
    data: OutputErrorData,
    start: Mapping[str, float],
    *,
    gain_unit: str = "y/u",
    resolution: float = 0.0,
    max_nfev: int = 200,
    fit_offset: bool = False,
    y0_stderr: float | None = None,
    fit_instants: bool = False,
    noise_std: float = 0.0,
) -> ModelFit:
    """Output-error fit (method ``"output-error"``): simulate the model on the logged input and
    fit its output to the logged ``y`` by nonlinear least squares.

    The parameters are the structure's (with ``fit_offset``, also a constant offset of ``y``,
    ``fit_quality.y_offset``, for when the baseline ``y0`` is only a guess).  ``y0_stderr`` is
    the standard error of a measured ``y0`` (the baseline mean): its error is common to every
    residual, and its effect on the parameters is added to their covariance (without it the
    FOPDT's z-scores had a spread of 1.33 on noisy tests).  Standard errors
    come from the Jacobian at the optimum, ``s^2 (J^T J)^-1`` with ``s^2`` the residual
    variance (they assume white residuals: with model error they are optimistic).
    Residuals are weighted by ``data.weight`` when it is set.

    ``fit_instants`` (FOPDT and SOPDT, with reconstructed relay switches in ``data.events``):
    every reconstructed switch instant is fitted too, inside its log interval, see
    :func:`_fit_with_instants`; the fitted instants are in ``ModelFit.instants``.

    ``fit_quality``: ``rms`` [y], ``nrmse`` (rms of the residuals over the rms of ``y``
    about its mean), ``fit_percent`` (``100 (1 - nrmse)``), ``n_samples``, ``n_params``,
    ``aic``, ``bic`` (``N ln(max(SSR/N, resolution^2)) + k p``).

    Raises
    ------
    FitError
        The optimiser fails or the parameters are not finite.
    """
    ev = data.events
    if (
        fit_instants
        and ev is not None
        and ev.movable is not None
        and ev.movable.size
        and structure in ("fopdt", "sopdt")
    ):
        return _fit_with_instants(
            structure,
            data,
            start,
            gain_unit=gain_unit,
            resolution=resolution,
            max_nfev=max_nfev,
            fit_offset=fit_offset,
            y0_stderr=y0_stderr,
            noise_std=noise_std,
        )
    return _fit_output_error_held(
        structure,
        data,
        start,
        gain_unit=gain_unit,
        resolution=resolution,
        max_nfev=max_nfev,
        fit_offset=fit_offset,
        y0_stderr=y0_stderr,
    )
