"""Pick the ``u``/``y``/``sp`` signals from the names a file offers, when the user gave none."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

from ..errors import SignalNotFoundError

__all__ = ["resolve_roles", "ROLE_PAIRS"]

#: Conventional (u, y) name pairs, tried in order; matching ignores case and the characters
#: ``-_ .`` and is done on the last component of a name (``/loop1/pid.OP`` -> ``op``).
ROLE_PAIRS: tuple[tuple[str, str], ...] = (
    ("u", "y"),
    ("op", "pv"),
    ("out", "pv"),
    ("mv", "cv"),
    ("mv", "pv"),
    ("output", "input"),
    ("command", "processvalue"),
    ("controlleroutput", "processvalue"),
    ("cmd", "meas"),
)
SP_NAMES: tuple[str, ...] = ("sp", "setpoint", "ysp", "ref", "reference", "r")


def _key(name: str) -> str:
    last = re.split(r"[/:]", name.strip())[-1]
    last = last.rsplit(".", 1)[-1] if "." in last and not last.replace(".", "").isdigit() else last
    return re.sub(r"[-_ .]", "", last).lower()


def resolve_roles(
    available: Iterable[str], roles: Mapping[str, str | None], *, path: str
) -> tuple[dict[str, str], list[str]]:
    """Return ``({role: name}, notes)``.

    Names given by the user must exist; missing ``u``/``y`` are picked when exactly one
    conventional pair matches.  ``notes`` says what was picked (for a report warning).

    Raises
    ------
    SignalNotFoundError
        A named signal is absent, or ``u``/``y`` cannot be picked unambiguously; the message
        lists the candidates.
    """
    names = list(dict.fromkeys(available))
    out: dict[str, str] = {}
    for role, name in roles.items():
        if name is None:
            continue
        if name not in names:
            raise SignalNotFoundError(
                f"{path}: no signal {name!r} for {role}; it has: {_listing(names)}"
            )
        out[role] = name
    notes: list[str] = []
    if "u" not in out or "y" not in out:
        by_key: dict[str, list[str]] = {}
        for n in names:
            by_key.setdefault(_key(n), []).append(n)
        found: list[tuple[str, str]] = []
        for ku, ky in ROLE_PAIRS:
            cu, cy = by_key.get(ku, []), by_key.get(ky, [])
            if "u" in out:
                cu = [out["u"]] if _key(out["u"]) == ku else []
            if "y" in out:
                cy = [out["y"]] if _key(out["y"]) == ky else []
            if len(cu) == 1 and len(cy) == 1:
                found.append((cu[0], cy[0]))
        found = list(dict.fromkeys(found))
        if len(found) != 1:
            what = "several pairs match" if found else "no conventional pair of names"
            raise SignalNotFoundError(
                f"{path}: cannot pick u/y ({what}); name them, candidates: {_listing(names)}"
            )
        out.setdefault("u", found[0][0])
        out.setdefault("y", found[0][1])
        notes.append(f"picked --u {out['u']!r} and --y {out['y']!r} from the signal names")
        if roles.get("sp") is None:
            sps = [n for n in names if _key(n) in SP_NAMES and n not in out.values()]
            if len(sps) == 1:
                out["sp"] = sps[0]
                notes.append(f"picked --sp {sps[0]!r}")
    return out, notes


def _listing(names: list[str], limit: int = 20) -> str:
    shown = ", ".join(names[:limit])
    return (
        shown + (f", ... ({len(names)} in all)" if len(names) > limit else "") if names else "none"
    )
