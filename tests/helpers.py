"""Shared test helpers (import as ``from helpers import ...``)."""

from __future__ import annotations

import json
from pathlib import Path

from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.simulate import Relay, Simulation, simulate

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def recording_of(sim: Simulation, *, with_sp: bool = False, path: str = "sim") -> Recording:
    """A Recording straight from a simulation (no file in between)."""
    sig = {
        "u": Signal(sim.t, sim.u, "u", kind="step"),
        "y": Signal(sim.t, sim.y, "y"),
    }
    if with_sp:
        sig["sp"] = Signal(sim.t, sim.sp, "sp")
    return Recording(sig, SourceInfo(path, "simulation"))


def rel_err(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def load_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def example3_test(plant: Plant | None = None) -> Simulation:
    """A 100 s input-biased relay test (h = 1, delta_i = 0.05) on ``plant`` (default the
    paper's Example 3, e^-2s/(10s+1)) at a 10 ms scan, at u0 = 50, y0 = 20, with 20 s of
    steady baseline before and 10 s after."""
    return simulate(
        plant if plant is not None else Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=100,
        scan_time=0.01,
        u0=50.0,
        y0=20.0,
        pre_time=20.0,
        post_time=10.0,
    )
