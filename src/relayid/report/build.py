"""The report of an analysis: its ``source`` and ``processing`` (:func:`build_report`) and a test's
entry (:func:`test_entry`) written from the typed records through :mod:`.codec`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from .._json import finite_tree
from .._zones import zone_name
from ..records import merge_warnings
from . import codec
from .document import Report

if TYPE_CHECKING:
    from ..analysis import TestAnalysis
    from ..records import Recording
    from ..sampling import Sampling
    from ..segment import Segmentation


def build_report(
    rec: Recording,
    sampling: Sampling,
    seg: Segmentation,
    entries: Sequence[Mapping[str, Any]],
    *,
    window: tuple[Any, Any, Any] | None,
    segment_options: Mapping[str, Any],
    u_limits: tuple[float | None, float | None],
) -> Report:
    """The report of an analysis: its ``source`` (the recording's, the SHA-256 joined if it was
    deferred, its sampling), the ``processing`` steps, the tests' ``entries``
    (:func:`test_entry`) and the segmenter's rejected stretches.  ``window``: the
    ``(start, end, test)`` the user chose (None: the whole recording)."""
    src = rec.source.resolved()
    source: dict[str, Any] = {
        "path": src.path,
        "format": src.format,
        "sha256": src.sha256,
        "signals": {
            r: src.names.get(r, rec.signals[r].name) if r in rec.signals else None
            for r in ("u", "y", "sp")
        },
        "epoch": rec.epoch.isoformat() if rec.epoch is not None else None,
        "timezone": zone_name(rec.zone) if rec.epoch is not None else None,
        "samples": {r: len(s) for r, s in rec.signals.items()},
    }
    if src.details:
        source["details"] = dict(src.details)
    source["sampling"] = codec.sampling_json(sampling)
    processing: list[dict[str, Any]] = [
        {"step": "read", "format": src.format},
        *(
            [{"step": "window", "start": window[0], "end": window[1], "test": window[2]}]
            if window is not None
            else []
        ),
        {"step": "segment", "options": dict(segment_options)},
        {"step": "estimate", "method": "paper (Shen, Wu & Yu 1996) with intervals"},
        {
            "step": "diagnose",
            "checks": "noise, chatter, drift, clipping, quantisation, saturation of u",
            "u_limits": list(u_limits),
        },
        {"step": "fit", "method": "atv"},
        {"step": "identify", "methods": "harmonics, frequency and output-error fits, tuning"},
    ]
    rejected = [
        {
            **codec.rejected_test_json(r),
            "start_time": rec.time_at(r.start),
            "end_time": rec.time_at(r.end),
        }
        for r in seg.rejected
    ]
    return Report(source, entries, tuple(rec.warnings), processing, seg.found, rejected)


def test_entry(result: TestAnalysis) -> dict[str, Any]:
    """The ``tests[]`` entry of the schema of one analysis pass's record (non-finite numbers
    as None)."""
    window, est, diag, ident = (
        result.window,
        result.estimates,
        result.diagnosis,
        result.identification,
    )
    rec, test, ref = window.recording, window.test, est.reference
    values = {k: codec.estimate_json(v) for k, v in est.values.items() if k != "D_observed"}
    if "D_observed" in est.values:
        values["D_observed"] = codec.estimate_json(est.values["D_observed"])
    entry: dict[str, Any] = {
        "test": test.test_index,
        "phase": result.phase,
        "window": {
            "start_s": test.start,
            "end_s": test.end,
            "start_time": rec.time_at(test.start),
            "end_time": rec.time_at(test.end),
        },
        "units": {"time": "s", "frequency": "rad/s", "u": rec.u.unit, "y": rec.y.unit},
        "relay": {
            "kind": test.kind,
            "h": test.h,
            "delta_i": test.delta_i,
            "delta_o": test.delta_o,
            "hysteresis": test.hysteresis,
            "u0": test.u0,
            "y0": test.y0,
            "u_high": test.u_high,
            "u_low": test.u_low,
            "action": "reverse" if test.action > 0 else "direct",
            "baseline_source": test.baseline_source,
            "baseline_span_s": list(test.baseline_span) if test.baseline_span else None,
            "noise_std": test.noise_std,
        },
        "periods": {
            "count": len(test.periods),
            "bounds_s": [[p.start, p.end] for p in test.periods],
            "indices": [p.index for p in test.periods],
            "starts_on": test.starts_on,
            "rejected": [codec.rejected_period_json(r) for r in test.rejected],
            "switches_up_s": [float(x) for x in test.switches_up],
            "switches_down_s": [float(x) for x in test.switches_down],
        },
        "sampling": {
            **(codec.sampling_json(test.sampling) if test.sampling is not None else {}),
            "switch_instants": dict(test.switch_info),
            **(
                {"y_between_samples": result.y_between_samples}
                if result.y_between_samples is not None
                else {}
            ),
        },
        "estimates": values,
        "models": [codec.fit_json(m) for m in result.models],
        "warnings": [codec.warning_json(w) for w in merge_warnings(result.warnings)],
        "kp_reference": {
            "source": ref.source,
            "u": ref.u,
            "y": ref.y,
            "u_stderr": ref.sigma_u,
            "y_stderr": ref.sigma_y,
        },
        "per_period": [dict(r) for r in est.per_period],
        "convergence": [dict(r) for r in est.convergence],
        "periods_needed": {k: dict(v) for k, v in result.periods_needed.items()},
    }
    entry.update(codec.diagnosis_json(diag))
    entry.update(codec.identification_json(ident))
    out: dict[str, Any] = finite_tree(entry)
    return out
