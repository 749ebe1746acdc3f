from __future__ import annotations

import pytest


@pytest.fixture
def run_cli(capsys):
    """Run ``relayid`` in-process; returns (exit status, stdout, stderr)."""
    from relayid.cli import main

    def _run(*args: object) -> tuple[int, str, str]:
        rc = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return rc, out, err

    return _run
