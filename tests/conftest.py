from __future__ import annotations

import os

import pytest

try:  # Hypothesis: derandomized by default (the suite, CI), explored at full strength on demand
    from hypothesis import settings as _hsettings

    _hsettings.register_profile("ci", derandomize=True, print_blob=True)
    _hsettings.register_profile("explore", derandomize=False, max_examples=2000)
    _hsettings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # (the test extra not installed: the Hypothesis tests cannot run anyway)
    pass


@pytest.fixture
def run_cli(capsys):
    """Run ``relayid`` in-process; returns (exit status, stdout, stderr)."""
    from relayid.cli import main

    def _run(*args: object) -> tuple[int, str, str]:
        rc = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return rc, out, err

    return _run


#: ``RELAYID_TEST_MUTATION``: a deliberate error planted in the core estimates, for
#: tests/test_mutations.py, which runs the accuracy tests with it and expects them to fail.
MUTATIONS = {
    "kp": "the area-ratio Kp 1e-4 (relative) high",
    "ku": "the exact Ku 0.1 % high",
}


@pytest.fixture(autouse=True, scope="session")
def _planted_mutation():
    """(Session scope: before the module-scoped fixtures that run the analyses.)"""
    import os

    which = os.environ.get("RELAYID_TEST_MUTATION")
    if not which:
        yield
        return
    with pytest.MonkeyPatch.context() as monkeypatch:
        _plant(monkeypatch, which)
        yield


def _plant(monkeypatch, which):
    from importlib import import_module  # (``relayid.identify`` is also a function's name)

    if which == "kp":
        # where _area_ratio_kp reads it (relayid.estimate re-exports it: issue 37's split)
        estimate = import_module("relayid.estimate.area_ratio")
        real = estimate.kp_interval

        def kp_interval(*args, **kwargs):
            kp, se, ci = real(*args, **kwargs)
            f = 1.0 + 1e-4
            return kp * f, se, None if ci is None else (ci[0] * f, ci[1] * f)

        monkeypatch.setattr(estimate, "kp_interval", kp_interval)
    elif which == "ku":
        # (the stage's steps, relayid.identify.stage, call it: patched where they read it)
        identify = import_module("relayid.identify.stage")
        real_up = identify.ultimate_point

        def ultimate_point(*args, **kwargs):
            from dataclasses import replace

            out = real_up(*args, **kwargs)  # an UltimatePoint (a frozen dataclass) or None
            return None if out is None else replace(out, Ku=out.Ku * 1.001)

        monkeypatch.setattr(identify, "ultimate_point", ultimate_point)
    else:
        raise ValueError(f"RELAYID_TEST_MUTATION={which!r}: not one of {sorted(MUTATIONS)}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """With ``RELAYID_REQUIRE_SHARED`` set (``.ci/run`` sets it where ``../shared`` exists), a
    test that skips because a file of ``shared/`` is missing fails instead: the real
    recordings must be read where they are present.  ``RELAYID_REQUIRE_BROWSER`` (set by
    ``.ci/run`` where it installed chromium) does the same for the browser tests."""
    outcome = yield
    rep = outcome.get_result()
    if not rep.skipped:
        return
    reason = str(rep.longrepr[2] if isinstance(rep.longrepr, tuple) else rep.longrepr)
    for env, mark in (
        ("RELAYID_REQUIRE_SHARED", "shared/"),
        ("RELAYID_REQUIRE_BROWSER", "chromium"),
    ):
        if os.environ.get(env) and mark in reason:
            rep.outcome = "failed"
            rep.longrepr = f"skipped where its input is present ({env}): {reason}"
