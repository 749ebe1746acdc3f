"""Panel 2: the convergence of ``Kp``, ``Ku`` and ``wu`` with the number of periods."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..report import TestResult
from .shared import _g, _label, _note, _num, _unit, _value

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes


def _panel_convergence(
    axes: Sequence[Axes], test: TestResult, true_values: Mapping[str, float] | None
) -> None:
    conv = test.convergence
    if not conv:
        _note(axes[1], "no convergence table in the report")
    n = np.array([c.get("periods", k + 1) for k, c in enumerate(conv)], float)
    names = {"Kp": "Kp", "Ku": "Ku", "wu": "wu"}
    for ax, key in zip(axes, ("Kp", "Ku", "wu"), strict=True):
        v = np.array([_num(c.get(key)) for c in conv], float)
        ci = [c.get(f"{key}_ci95") or (None, None) for c in conv]
        lo = np.array([_num(a) for a, _ in ci], float)
        hi = np.array([_num(b) for _, b in ci], float)
        ax.set_ylabel(_label(names[key], _unit(test, key)), fontsize=8)
        final = _value(test, key)
        true = (true_values or {}).get(key)
        if v.size and np.isfinite(lo).any():
            ax.fill_between(n, lo, hi, color="tab:blue", alpha=0.22, lw=0, label="95 % interval")
        if v.size and np.isfinite(v).any():
            ax.plot(n, v, "o-", color="tab:blue", ms=3, lw=1, label="after n periods")
        elif conv:
            _note(ax, f"no {key} in this test")
        if math.isfinite(final):
            ax.axhline(final, color="k", ls="--", lw=0.9, label="final value")
            ax.annotate(
                f"final {_g(final, 5)}",
                (0.01, 0.96),
                xycoords="axes fraction",
                ha="left",
                va="top",
                fontsize=7,
            )
        if true is not None and math.isfinite(true):
            ax.axhline(true, color="tab:red", ls=":", lw=1.3, label="true value")
            ax.annotate(
                f"true {_g(true, 5)}",
                (0.01, 0.04),
                xycoords="axes fraction",
                ha="left",
                va="bottom",
                fontsize=7,
                color="tab:red",
            )
        vals = [x for x in (*v[np.isfinite(v)], final, true) if x is not None and math.isfinite(x)]
        if vals:
            a, b = min(vals), max(vals)
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            half = max(1.3 * half, 0.005 * abs(mid), 1e-12)  # at least +-0.5 %: flat is flat
            ax.set_ylim(mid - half, mid + half)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.tick_params(labelsize=7)
        if ax is not axes[-1]:
            ax.tick_params(labelbottom=False)
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        axes[0].legend(handles, labels, loc="upper right", fontsize=6.5, ncol=4, framealpha=0.8)
    axes[-1].set_xlabel("number of periods averaged", fontsize=8)
    axes[0].set_title(
        "(2) convergence with the number of periods (95 % band)", loc="left", fontsize=9.5
    )
