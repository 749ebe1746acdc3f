"""The shared ``read`` (:func:`build_recording`): the roles' signals looked up or picked,
decoded, cleaned of implausible stamps and non-finite values, and made a
:class:`~relayid.records.Recording`."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

import numpy as np

from ....errors import ReaderError, SignalNotFoundError, TruncatedFileError
from ....records import Recording, Signal, SourceInfo, Warning_, handover
from ..._base import BackgroundHash, ReadOptions
from .decode import _decode_targets, _Decoded, _Targets
from .naming import _lookup, _name_map, _no_signals_error, _TopicInfo, _topics
from .scan import Scan
from .stamps import _epoch_ns, _to_datetime, plausible_stamps


def _completeness(
    scan: Scan, topics: Iterable[str], counts: Mapping[str, int], path: str
) -> list[Warning_]:
    warns: list[Warning_] = []
    for topic in topics:
        n = counts.get(topic, 0)
        exp = scan.expected.get(topic) if scan.expected is not None else None
        if exp is not None and n < exp:
            warns.append(
                Warning_(
                    "missing-messages",
                    f"{path}: read {n} of the {exp} messages on {topic} that the file's metadata"
                    " counts",
                )
            )
    return warns


def build_recording(
    path: str,
    fmt: str,
    roles: Mapping[str, str | None],
    opts: ReadOptions,
    catalog: Callable[[], Scan],
    load: Callable[[set[str]], Scan],
) -> Recording:
    """Shared ``read``: names from ``catalog()``, payloads of the needed topics from ``load``."""
    time_source = opts.time_source or "log"
    if time_source not in ("log", "header"):
        raise ReaderError(f"{path}: time source must be 'log' or 'header', not {time_source!r}")
    sha = BackgroundHash(path)  # hashed while the container is read
    cat = catalog()
    topics = _topics(cat.streams)
    cut = f"{path}: the file is truncated and holds no complete message of %s before the damage"
    targets, notes = _role_targets(path, roles, cat, topics, cut)
    need = {t for t, _ in targets.values()}
    scan = load(need)
    loaded = _topics([s for s in scan.streams if s.topic in need])
    warns = list(scan.warnings)
    warns += [Warning_("signals-picked", n) for n in notes]
    decoded, counts = _decode_targets(path, loaded, targets, sorted(need), time_source, warns)
    warns += _completeness(scan, sorted(need), counts, path)
    _drop_bad_samples(path, targets, decoded, warns)
    missing = sum(w.code == "missing-file" for w in scan.warnings)
    cut_or_missing = (scan.truncated, cut, missing)
    epoch = _epoch_ns(min(_first_stamps(path, targets, decoded, topics, *cut_or_missing)))
    signals: dict[str, Signal] = {}
    for role in ("u", "y", "sp", "ambient"):
        if role not in targets:
            continue
        topic, leaf = targets[role]
        t, v = decoded[topic][leaf]
        signals[role] = Signal(
            handover((t - epoch) / 1e9),
            handover(v),
            topics[topic].name(leaf),
            None,
            "step" if role == "u" else "linear",
        )
    details = dict(scan.details)
    details["message_counts"] = counts
    if scan.expected is not None:
        details["expected_counts"] = {t: scan.expected.get(t) for t in sorted(need)}
    details["time_source"] = time_source
    source = SourceInfo(
        path=path,
        format=fmt,
        sha256=sha.result(),
        names={r: s.name for r, s in signals.items()},
        details=details,
    )
    return Recording(signals, source, _to_datetime(epoch), tuple(_dedupe(warns)))


def _role_targets(
    path: str,
    roles: Mapping[str, str | None],
    cat: Scan,
    topics: Mapping[str, _TopicInfo],
    cut: str,
) -> tuple[_Targets, list[str]]:
    """The topic and leaf of each role: the given names looked up, the others picked by
    :func:`~relayid.io.roles.resolve_roles` (and its notes of what it picked); a name not
    found in a truncated file is a :class:`TruncatedFileError`."""
    from ...roles import resolve_roles

    names, canonical = _name_map(topics)
    given = {r: n for r, n in roles.items() if n is not None}
    if roles.get("u") is None or roles.get("y") is None:
        err = _no_signals_error(path, topics)
        if err is not None:
            if cat.truncated:
                raise TruncatedFileError(cut % "any numeric signal") from err
            raise err
    targets: _Targets = {}
    for role, name in given.items():
        try:
            targets[role] = _lookup(name, names, topics, path)
        except SignalNotFoundError as err:
            if cat.truncated:
                raise TruncatedFileError(cut % repr(name)) from err
            raise
    canon_roles = {
        r: (topics[targets[r][0]].name(targets[r][1]) if r in targets else None) for r in roles
    }
    avail = list(canonical) + [
        topics[t].name(leaf) for t, leaf in targets.values() if topics[t].name(leaf) not in names
    ]
    picked, notes = resolve_roles(avail, canon_roles, path=path)
    for role, name in picked.items():
        if role not in targets:
            targets[role] = names[name]
    return targets, notes


def _drop_bad_samples(
    path: str, targets: _Targets, decoded: _Decoded, warns: list[Warning_]
) -> None:
    """Drop, in ``decoded``, the samples of implausible stamps (:func:`plausible_stamps`) and
    the values that are not finite (a damaged payload decodes to NaN or inf)."""
    keys = {role: f"{topic}.{leaf}" if leaf else topic for role, (topic, leaf) in targets.items()}
    masks, stamp_warns = plausible_stamps(
        {keys[r]: decoded[tp][lf][0] for r, (tp, lf) in targets.items()}, path
    )
    warns += stamp_warns
    for role, (topic, leaf) in targets.items():
        t, v = decoded[topic][leaf]
        m = masks[keys[role]]
        finite = np.isfinite(v)
        if not finite.all():  # a damaged payload decodes to NaN or inf
            n_bad = int(np.count_nonzero(~finite & m))
            warns.append(
                Warning_(
                    "bad-values-dropped",
                    f"{path}: {keys[role]}: dropped {n_bad} of {v.size} values that are not "
                    "finite numbers (NaN or inf)",
                )
            )
            m = m & finite
        if not m.all():
            decoded[topic][leaf] = (t[m], v[m])


def _first_stamps(
    path: str,
    targets: _Targets,
    decoded: _Decoded,
    topics: Mapping[str, _TopicInfo],
    truncated: bool,
    cut: str,
    missing: int = 0,
) -> list[int]:
    """The first stamp (ns) of each signal; a signal without samples is an error (naming the
    ``missing`` storage files of a bag that may have held them)."""
    firsts = []
    for topic, leaf in targets.values():
        t, _v = decoded[topic][leaf]
        if t.size == 0:
            if truncated:
                raise TruncatedFileError(cut % repr(topics[topic].name(leaf)))
            raise ReaderError(
                f"{path}: signal {topics[topic].name(leaf)} has no samples"
                + (
                    f" ({missing} storage file(s) listed in metadata.yaml are missing)"
                    if missing
                    else ""
                )
            )
        firsts.append(int(t[0]))
    return firsts


def _dedupe(warns: list[Warning_]) -> list[Warning_]:
    return list(dict.fromkeys(warns))
