"""The seeded mutation fuzzing of every reader (``harness.py``) and Hypothesis on the shapes
of CSV and TOML input and on numeric extremes.  ``RELAYID_FUZZ_N`` sets the mutants per format
(default 40: 360 in about 20 s); ``RELAYID_FUZZ_SEED`` moves the seeds, for longer runs::

    RELAYID_FUZZ_N=2000 RELAYID_FUZZ_SEED=5000 python -m pytest tests/fuzz -q
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import FORMATS  # noqa: E402

HERE = Path(__file__).resolve().parent
N = int(os.environ.get("RELAYID_FUZZ_N", "40"))
SEED = int(os.environ.get("RELAYID_FUZZ_SEED", "0"))


@pytest.mark.parametrize("fmt", FORMATS)
def test_mutants_give_a_clean_error_or_a_sane_recording(fmt):
    """Truncated, flipped, inserted, deleted, duplicated, zeroed, huge length fields, broken
    metadata: no traceback, no hang (20 s a mutant), memory bounded (2 GiB address space in a
    child process), and either a one-line error naming the file or sane signals whose changed
    sample counts are warned (see ``harness.py``)."""
    src = str(HERE.parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    # one BLAS thread: on a machine with many cores its buffers alone would eat the limit
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, str(HERE / "harness.py"), "--format", fmt, "--n", str(N)]
        + ["--seed", str(SEED), "--memory-mib", "2048"],
        capture_output=True,
        text=True,
        timeout=60 + 25 * N,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    fails = json.loads(proc.stdout.strip().splitlines()[-1])[fmt]
    assert fails == [], "\n".join(fails)


# -- Hypothesis: shapes of text input -------------------------------------------------------------

_cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**20), 10**20).map(str),
    st.sampled_from(["", "nan", "NaN", "inf", "-", "Bad", "I/O Timeout", "1,5", "1e999", '"x"']),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=8),
)
_time = st.one_of(
    st.integers(0, 10**6).map(str),
    st.sampled_from(["2026-03-05T08:00:00Z", "2026-03-05 08:00:00.5", "31/04/2026 00:00", "x"]),
)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    header=st.lists(
        st.sampled_from(["t", "time", "OP", "PV", "SP", "tag", "value", "x", ""]),
        min_size=1,
        max_size=5,
    ),
    rows=st.lists(st.lists(st.one_of(_cell, _time), min_size=0, max_size=6), max_size=40),
    sep=st.sampled_from([",", ";", "\t", "|"]),
)
def test_any_csv_text_is_read_or_refused_in_one_line(tmp_path, header, rows, sep):
    from relayid import io as rio
    from relayid.errors import RelayIdError

    p = tmp_path / "h.csv"
    p.write_text("\n".join([sep.join(header)] + [sep.join(r) for r in rows]) + "\n")
    try:
        rec = rio.read(p)
    except RelayIdError as err:
        assert "\n" not in str(err) and "h.csv" in str(err)
        return
    for s in rec.signals.values():
        assert all(math.isfinite(x) for x in s.t) and all(math.isfinite(x) for x in s.values)


_toml_value = st.recursive(
    st.one_of(
        st.integers(-(2**63), 2**63 - 1),
        st.floats(allow_nan=True),
        st.booleans(),
        st.text(max_size=10),
    ),
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)
_keys = st.sampled_from(
    [
        "name",
        "match",
        "u",
        "y",
        "sp",
        "u0",
        "y0",
        "scan_time",
        "start",
        "end",
        "test",
        "u_min",
        "u_max",
        "settle_tolerance",
        "jobs",
        "format",
        "timezone",
        "time_source",
        "x",
    ]
)


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    loops=st.lists(st.dictionaries(_keys, _toml_value, max_size=6), max_size=3),
    defaults=st.dictionaries(_keys, _toml_value, max_size=4),
)
def test_any_loop_table_is_loaded_or_refused_in_one_line(tmp_path, loops, defaults):
    import tomllib

    from relayid.config import load_config
    from relayid.errors import RelayIdError

    def val(v):  # type: ignore[no-untyped-def]
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return (
                "nan"
                if math.isnan(v)
                else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
            )
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return "{" + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items()) + "}"

    text = "[defaults]\n" + "".join(f"{k} = {val(v)}\n" for k, v in defaults.items())
    for lp in loops:
        text += "\n[[loop]]\n" + "".join(f"{k} = {val(v)}\n" for k, v in lp.items())
    try:
        tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError):
        pass  # not TOML: still must be refused in one line below
    p = tmp_path / "loops.toml"
    p.write_text(text)
    try:
        load_config(p)
    except RelayIdError as err:
        assert "\n" not in str(err).strip(), str(err)


# -- Hypothesis: numeric extremes ---------------------------------------------------------


@pytest.fixture(scope="module")
def base_recording():  # type: ignore[no-untyped-def]
    sys.path.insert(0, str(HERE.parent))
    from helpers import recording_of

    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(h=1.0, delta_i=0.05),
        duration=80,
        scan_time=0.1,
        pre_time=10,
    )
    return recording_of(sim)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    value_exp=st.integers(-320, 308),
    time_exp=st.integers(-10, 300),
    wild=st.lists(
        st.tuples(st.integers(0, 899), st.sampled_from([1e308, -1e308, 9.2e18, math.inf, 1e-320])),
        max_size=3,
    ),
)
def test_numeric_extremes_give_an_answer_or_a_clear_error(
    base_recording, value_exp, time_exp, wild
):
    """Values scaled by 10^-320..10^308, times by 10^-10..10^300, a few wild samples: a report
    with a finite Kp or a RelayIdError, never OverflowError or ZeroDivisionError."""
    from dataclasses import replace

    import numpy as np

    from relayid.analyze import analyze
    from relayid.errors import RelayIdError

    sigs = {}
    for role, s in base_recording.signals.items():
        v = s.values * 10.0**value_exp if value_exp < 308 else s.values * 1e308
        v = np.array(v)
        for k, x in wild:
            if k < v.size:
                v[k] = x
        sigs[role] = replace(s, t=s.t * 10.0**time_exp, values=v)
    rec = replace(base_recording, signals=sigs)
    with np.errstate(all="ignore"):
        try:
            rep = analyze(rec).to_dict()
        except RelayIdError as err:
            assert "\n" not in str(err)
            return
    kp = rep["tests"][0]["estimates"]["Kp"]["value"]
    assert kp is None or math.isfinite(kp)
