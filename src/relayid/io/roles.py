"""Pick the ``u``/``y``/``sp`` signals from the names a file offers, when the user gave none."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping

from ..errors import SignalNotFoundError

__all__ = ["resolve_roles", "ROLE_PAIRS"]

#: Conventional (u, y) name pairs, tried in order; matching ignores case and the characters
#: ``-_ .`` and is done on the last component of a name (``/loop1/pid.OP`` -> ``op``), else on
#: its last word within one loop (``TIC101_OP``), else with a ``.PV`` all names end in taken
#: off (``U21_TIC101/OUT.PV``); see :func:`resolve_roles`.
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


# A keying: name -> (group, key): a pair is two names of one group whose keys are a pair of
# ROLE_PAIRS.  Tried in order, the first keying that finds a pair is used:
#
# 1. the last component of the name (``/loop1/pid.OP`` -> ``op``), one group;
# 2. the last word of the name and the loop before it (``TIC101_OP`` -> (``tic101``, ``op``),
#    ``TIC-101 OP`` -> (``tic101``, ``op``)): the two of a pair name the same loop;
# 3. with an attribute every name ends in taken off (``.PV`` of a PI AF path:
#    ``U21_TIC101/OUT.PV`` -> (``u21_tic101``, ``out``), ``U21_TIC101/PV.PV`` -> ``pv``).

_WORDS = re.compile(r"[-_ ./:]+")


def _words_key(name: str) -> tuple[str, str]:
    words = [w for w in _WORDS.split(name.strip()) if w]
    if len(words) < 2:
        return "", _key(name)
    return "".join(words[:-1]).lower(), words[-1].lower()


def _suffix_keying(names: list[str]) -> Callable[[str], tuple[str, str]] | None:
    """Keying 3 when every name with a ``.`` (two or more) ends in one ``.ATTRIBUTE`` (None:
    they do not; a name without a ``.``, a time or a lone tag, keeps keying 1)."""
    dotted = [n for n in names if "." in n]
    ends = {n.rsplit(".", 1)[-1] for n in dotted}
    if len(dotted) < 2 or len(ends) != 1:
        return None
    end = "." + ends.pop()
    if not end[1:] or end[1:].isdigit():
        return None

    def key(name: str) -> tuple[str, str]:
        if not name.endswith(end):
            return "", _key(name)
        stem = name[: -len(end)]
        parts = re.split(r"[/:]", stem)
        return "/".join(parts[:-1]).lower(), _key(parts[-1]) if parts[-1] else ""

    return key


def _pairs(
    names: list[str], keying: Callable[[str], tuple[str, str]], given: Mapping[str, str]
) -> list[tuple[str, str]]:
    """The conventional pairs of ``names`` by ``keying`` (the roles already given fixed)."""
    by_key: dict[tuple[str, str], list[str]] = {}
    for n in names:
        by_key.setdefault(keying(n), []).append(n)
    groups = dict.fromkeys(g for g, _k in by_key)
    found: list[tuple[str, str]] = []
    for g in groups:
        for ku, ky in ROLE_PAIRS:
            cu, cy = by_key.get((g, ku), []), by_key.get((g, ky), [])
            if "u" in given:
                cu = [given["u"]] if keying(given["u"]) == (g, ku) else []
            if "y" in given:
                cy = [given["y"]] if keying(given["y"]) == (g, ky) else []
            if len(cu) == 1 and len(cy) == 1:
                found.append((cu[0], cy[0]))
    return list(dict.fromkeys(found))


def _keyings(names: list[str]) -> list[Callable[[str], tuple[str, str]]]:
    out: list[Callable[[str], tuple[str, str]]] = [lambda n: ("", _key(n)), _words_key]
    suffix = _suffix_keying(names)
    if suffix is not None:
        out.append(suffix)
    return out


def resolve_roles(
    available: Iterable[str], roles: Mapping[str, str | None], *, path: str
) -> tuple[dict[str, str], list[str]]:
    """Return ``({role: name}, notes)``.

    Names given by the user must exist; missing ``u``/``y`` are picked when exactly one
    conventional pair matches (by the first keying above that finds one).  ``notes`` says what
    was picked (for a report warning).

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
        found: list[tuple[str, str]] = []
        for keying in _keyings(names):
            found = _pairs(names, keying, out)
            if found:
                break
        if len(found) != 1:
            what = "several pairs match" if found else "no conventional pair of names"
            raise SignalNotFoundError(
                f"{path}: cannot pick u/y ({what}); name them, candidates: {_listing(names)}"
            )
        out.setdefault("u", found[0][0])
        out.setdefault("y", found[0][1])
        notes.append(f"picked --u {out['u']!r} and --y {out['y']!r} from the signal names")
        if roles.get("sp") is None:
            group = keying(out["y"])[0]
            sps = [
                n
                for n in names
                if keying(n)[0] == group and keying(n)[1] in SP_NAMES and n not in out.values()
            ]
            if len(sps) == 1:
                out["sp"] = sps[0]
                notes.append(f"picked --sp {sps[0]!r}")
    return out, notes


def _listing(names: list[str], limit: int = 20) -> str:
    shown = ", ".join(names[:limit])
    return (
        shown + (f", ... ({len(names)} in all)" if len(names) > limit else "") if names else "none"
    )
