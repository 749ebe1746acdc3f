"""Shared test helpers (import as ``from helpers import ...``)."""

from __future__ import annotations

import json
from pathlib import Path

from relayid.records import Recording, Signal, SourceInfo
from relayid.simulate import Simulation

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
