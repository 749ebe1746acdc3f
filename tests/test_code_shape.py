"""Issue 16's size rule for the package: no function over 80 lines (its docstring counted).
The complexity rule (mccabe, at most 15) is ruff's, configured in pyproject.toml."""

from __future__ import annotations

import sys

from helpers import REPO

sys.path.insert(0, str(REPO / "scripts"))
from check_functions import long_functions  # noqa: E402


def test_no_function_of_the_package_is_over_80_lines():
    found = long_functions(REPO / "src" / "relayid", 80)
    assert found == [], "\n".join(f"{p}:{line}: {name} is {n} lines" for p, line, name, n in found)
