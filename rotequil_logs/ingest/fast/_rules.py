"""Which topics a mapping can use: the fast paths decode only those in full."""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Mapping
from typing import Any

__all__ = ["topic_filter"]


def topic_filter(
    mapping: Mapping[str, Any],
    streams: Collection[str] | None = None,
    *,
    extra: Collection[str] = (),
) -> Callable[[str], bool]:
    """A predicate: True for topic names some ``[[stream]]`` rule of ``mapping`` matches.

    Parameters
    ----------
    mapping : Mapping
        A loaded, validated mapping (:func:`rotequil_logs.ingest.mapping.load_mapping`).
    streams : collection of str, optional
        Only rules of these canonical kinds count; all rules when None.
    extra : collection of str
        Topic names the adapter itself reads (GPS time for the start time...).
    """
    names: set[str] = set(extra)
    patterns: list[re.Pattern[str]] = []
    match_all = False
    for rule in mapping.get("stream", []):
        if streams is not None and rule.get("kind") not in streams:
            continue
        if "topic" in rule:
            names.add(str(rule["topic"]))
        elif "topic_pattern" in rule:
            patterns.append(re.compile(str(rule["topic_pattern"])))
        else:
            match_all = True  # a rule on the message type only: any topic may be it

    def wanted(name: str) -> bool:
        return match_all or name in names or any(p.fullmatch(name) for p in patterns)

    return wanted
