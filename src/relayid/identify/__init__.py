"""Identification beyond the describing function (issue 5): harmonic analysis, the exact
ultimate point, frequency-domain and output-error model fits, model choice, replay, tuning.

:func:`identify` is called by :mod:`relayid.analyze` for every relay test; it returns the
report fields it adds (``harmonics``, ``frequency_response``, ``ultimate``, ``recommended``,
``replay``, ``tuning``), further ``models[]`` entries and warnings.

Steps:

1. **Harmonics** (:mod:`relayid.harmonics`): exact points ``G(j k w0)`` from the Fourier
   coefficients of ``u`` and ``y`` over the settled periods, with period-to-period standard
   errors.
2. **Frequency fits** (method ``"frequency"``): FOPDT and SOPDT by weighted least squares on those
   points plus ``G(0) = Kp`` (the area ratio, weighted by its own period-to-period standard
   error; left out when the relay has no net area); IPDT and FOIPDT on the points alone.
3. **Output-error fits** (method ``"output-error"``), started from the frequency fits: each model
   simulated on the logged ``u`` (exact ZOH, fractional dead time) and fitted to the logged ``y``
   over the whole test, from the steady baseline before it (start-up transient included) to its
   end.
4. **Model choice**: the lowest BIC of the output-error fits, ``N ln(max(SSR/N, (1e-3 a)^2)) +
   p ln N`` -- the residual variance is floored at a thousandth of the oscillation amplitude
   ``a``, so that noise-free fits exact to rounding do not win on rounding -- except that a model
   whose extra lag is below 2 % of the main one (``tau2 < 0.02 tau1``; FOIPDT ``tau < 0.02 D``)
   gives way to the simpler model (the paper's Example 3 argument).  An integrating model that
   wins is flagged (warning ``integrating-process``: a level loop?).  The paper's structure
   check, the atv FOPDT's calculated dead time against the observed one, is reported alongside.
5. **Ultimate point**: the phase crossover of the recommended model, corrected by the complex
   ratio measured/model at the harmonic nearest to it (the fundamental, a few per cent from
   ``wu``), found by root finding: where the model is exact the correction is 1, where it is
   approximate (a fourth-order lag fitted by a SOPDT) the measured point next to ``wu`` pins it.
   The correction is applied only when the model misses that point by more than three of its
   standard errors (and 0.2 %): otherwise the model's own crossover is the better estimate.
   (Interpolating the ratio towards the second harmonic would import the model's error there.)
   Without a usable model: interpolation between the two harmonics that bracket -180 degrees.
6. **Replay**: the relay test re-simulated on the recommended model (same relay, scan time,
   baseline) with :func:`relayid.simulate.simulate`; its period, amplitude and duty ratio (the
   fraction of the period with ``u`` high) against the measured ones.
7. **Tuning** (:mod:`relayid.tuning`) on the recommended model and on ``(Ku, 2 pi/wu)`` of the
   exact ultimate point.

The modules: :mod:`.options` (:class:`IdentifyOptions`, :class:`Identification`),
:mod:`.stage` (:func:`identify` and its steps), :mod:`.fits` (the fits' start, the area-ratio
DC point, the switching-level starts, the instants' uncertainty), :mod:`.choice` (the model
choice and the trust checks), :mod:`.ultimate` (the ultimate point and its uncertainty) and
:mod:`.replays` (:func:`replay`).  Every name of the former module ``identify.py`` is
importable from here, its private parts (``_cycle_stats``, ...) as well.
"""

from __future__ import annotations

from .choice import EVIDENCE_CAP as EVIDENCE_CAP
from .choice import _candidates as _candidates
from .choice import _fundamental_check as _fundamental_check
from .choice import _gain_check as _gain_check
from .choice import _paper_check as _paper_check
from .choice import _recommend as _recommend
from .choice import _trust as _trust
from .fits import LEAD_SAMPLES as LEAD_SAMPLES
from .fits import LEVEL_STARTS as LEVEL_STARTS
from .fits import MISFIT_RMS as MISFIT_RMS
from .fits import _fits_down_to as _fits_down_to
from .fits import _instant_uncertainty as _instant_uncertainty
from .fits import _kp_with_stderr as _kp_with_stderr
from .fits import _level_starts as _level_starts
from .fits import _no_rest_before as _no_rest_before
from .fits import _rms as _rms
from .fits import _settling_time as _settling_time
from .fits import fit_start as fit_start
from .fits import periodic_lead as periodic_lead
from .options import Identification as Identification
from .options import IdentifyOptions as IdentifyOptions
from .replays import MAX_REPLAY_SCANS as MAX_REPLAY_SCANS
from .replays import _against_log as _against_log
from .replays import _cycle_stats as _cycle_stats
from .replays import _logged_noise as _logged_noise
from .replays import _logged_switches as _logged_switches
from .replays import _LoggedNoise as _LoggedNoise
from .replays import _loop as _loop
from .replays import _replay_at as _replay_at
from .replays import _replay_relay as _replay_relay
from .replays import _replay_scans as _replay_scans
from .replays import replay as replay
from .stage import _hand_over as _hand_over
from .stage import _Steps as _Steps
from .stage import identify as identify
from .ultimate import ULTIMATE_EXTRAPOLATION as ULTIMATE_EXTRAPOLATION
from .ultimate import ULTIMATE_MAX_REL_HALF_WIDTH as ULTIMATE_MAX_REL_HALF_WIDTH
from .ultimate import _measured_crossover as _measured_crossover
from .ultimate import _model_crossover as _model_crossover
from .ultimate import _settling_harmonics as _settling_harmonics
from .ultimate import _union as _union
from .ultimate import ultimate_doubt as ultimate_doubt
from .ultimate import ultimate_point as ultimate_point
from .ultimate import ultimate_uncertainty as ultimate_uncertainty

__all__ = ["Identification", "IdentifyOptions", "identify", "ultimate_point", "replay"]
