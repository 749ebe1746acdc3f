"""Model fits.

Methods ``"frequency"`` and ``"output-error"`` (issue 5, below the paper's fits): weighted least
squares on the exact points of the frequency response (:mod:`relayid.harmonics`) plus the DC
gain, and the output-error fit of a model simulated on the logged ``u`` (exact zero-order hold,
fractional dead time, closed-form discretisation and ``scipy.signal.lfilter``) to
the logged ``y``.  Structures: FOPDT, SOPDT, IPDT ``Kv e^{-Ds}/s`` and FOIPDT
``Kv e^{-Ds}/(s (tau s + 1))``.

Method ``"atv"`` (autotune variation, Shen, Wu & Yu 1996, Eqs. 28-33): from the steady-state
gain ``Kp`` (area ratio) and the describing-function ultimate point ``(Ku, wu)``.

* FOPDT ``Kp e^{-Ds}/(tau s + 1)``: ``tau`` from the magnitude condition (Eq. 29), ``D`` from the
  phase condition (Eq. 30) -- the dead time is *calculated*, so comparing it with the observed one
  checks the structure.
* SOPDT ``Kp e^{-Ds}/((tau1 s + 1)(tau2 s + 1))``: ``D`` observed from the response, then
  ``tau1 >= tau2`` from Eqs. 32-33.  With ``alpha = atan(wu tau1)``, ``beta = atan(wu tau2)``
  the two conditions read ``alpha + beta = pi - wu D`` and ``cos(alpha) cos(beta) = 1/(Kp Ku)``,
  so ``cos(alpha - beta) = 2/(Kp Ku) - cos(alpha + beta)``: a closed-form solution, real when the
  right-hand side lies in ``[-1, 1]``.

The modules: :mod:`.atv` (the paper's closed-form fits), :mod:`.structures` (the model
structures' units, plants and responses), :mod:`.uncertainty` (covariance, standard errors and
intervals of a least-squares fit), :mod:`.frequency` (the frequency fit), :mod:`.oe_data` (a log
prepared for the output-error fits), :mod:`.simulation` (the structures simulated on a
zero-order hold), :mod:`.held` (the output-error fit with the switch instants held),
:mod:`.instants` (the joint fit of the model and the switch instants) and
:mod:`.output_error` (:func:`fit_output_error`, which chooses between the two).
"""

from __future__ import annotations

# the model structures and their exact event responses (re-exported: fit.STRUCTURES ...)
from .._numerics.lti import INTEGRATING as INTEGRATING
from .._numerics.lti import LOOP_TERMS as LOOP_TERMS
from .._numerics.lti import STRUCTURES as STRUCTURES
from .._numerics.lti import EventInput as EventInput
from .._numerics.lti import _expo_sums as _expo_sums
from .._numerics.lti import event_input as event_input
from .._numerics.lti import event_response as event_response
from .._numerics.lti import event_response_jac as event_response_jac
from .._numerics.lti import first_order_recursion as first_order_recursion
from .atv import fopdt_atv as fopdt_atv
from .atv import sopdt_atv as sopdt_atv
from .frequency import FREQ_NOISE_RMS as FREQ_NOISE_RMS
from .frequency import fit_frequency as fit_frequency
from .instants import CROSSING_COMMON as CROSSING_COMMON
from .instants import DENSE_JOINT as DENSE_JOINT
from .instants import InstantCovariance as InstantCovariance
from .oe_data import EVENTS_BELOW as EVENTS_BELOW
from .oe_data import OutputErrorData as OutputErrorData
from .oe_data import output_error_data as output_error_data
from .output_error import fit_output_error as fit_output_error
from .simulation import _sections_response as _sections_response
from .simulation import simulate_output as simulate_output
from .simulation import structure_filter as structure_filter
from .simulation import structure_sections as structure_sections
from .simulation import zoh_filter as zoh_filter
from .structures import model_freqresp as model_freqresp
from .structures import model_freqresp_jac as model_freqresp_jac
from .structures import model_plant as model_plant
from .structures import step_and_impulse as step_and_impulse
from .structures import structure_units as structure_units
from .uncertainty import POSITIVE_PARAMS as POSITIVE_PARAMS
from .uncertainty import _covariance as _covariance
from .uncertainty import param_interval as param_interval
from .uncertainty import with_covariance as with_covariance

__all__ = [
    "fopdt_atv",
    "sopdt_atv",
    "STRUCTURES",
    "model_plant",
    "model_freqresp",
    "structure_units",
    "fit_frequency",
    "OutputErrorData",
    "output_error_data",
    "zoh_filter",
    "structure_filter",
    "simulate_output",
    "fit_output_error",
    "EventInput",
    "event_input",
    "event_response",
    "step_and_impulse",
]
