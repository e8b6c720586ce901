"""Label matching: which of a trial's point labels a marker set's label denotes.

Owns :class:`LabelIndex` and :func:`normalised_label`. Labs write the same marker many ways
(``LASI``, ``Subject:LASI``, ``Pat01_LASI``, ``l asis``, ``L.ASIS``, ``L_IAS``); a specification
from a marker-set TOML matches, in this order:

1. exactly;
2. ignoring letter case, spaces, underscores, hyphens and dots and a Vicon ``Subject:`` prefix
   (``"r asis"``, ``"R_ASIS"`` and ``"Jane:RASIS"`` are all ``rasis``);
3. as 2., after removing a prefix that at least three quarters of the trial's labels share and
   that ends in a separator (``Pat01_``, ``S3-``, ``Subject 1 ``).

A specification may end in ``#n``: the n-th marker with that label (Motion Analysis Cortex gives
the medial knee and ankle markers the lateral ones' labels). ``seen`` marks the markers that have
at least one valid sample; an unseen marker (an empty duplicate) does not serve a specification.

No units or frames: labels only. May import: the standard library.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence

__all__ = ["LabelIndex", "normalised_label", "shared_prefix"]

_OCCURRENCE = re.compile(r"^(?P<label>.*?)#(?P<n>[1-9][0-9]*)$")
_SEPARATORS = re.compile(r"[\s_.\-]+")
_PREFIX_END = " _-."


def normalised_label(label: str) -> str:
    """``label`` without a ``Subject:`` prefix, separators (space ``_`` ``-`` ``.``) and case."""
    return _SEPARATORS.sub("", label.rsplit(":", 1)[-1]).casefold()


def shared_prefix(labels: Sequence[str]) -> str:
    """The longest prefix ending in a separator that at least 3/4 of ``labels`` (and at least
    three of them) share and that leaves each of those labels non-empty; ``""`` when none."""
    names = [label.rsplit(":", 1)[-1].strip() for label in labels]
    names = [n for n in names if n]
    if len(names) < 3:
        return ""
    need = max(3, -(-3 * len(names) // 4))
    counts: Counter[str] = Counter()
    for name in names:
        counts.update({name[: i + 1] for i, c in enumerate(name[:-1]) if c in _PREFIX_END})
    shared = [prefix for prefix, count in counts.items() if count >= need]
    return max(shared, key=lambda prefix: (len(prefix), prefix), default="")


class LabelIndex:
    """Look-up of label specifications in a trial's labels (see the module docstring)."""

    def __init__(self, labels: Sequence[str], seen: Sequence[bool] | None = None) -> None:
        self.labels = tuple(labels)
        self.seen = tuple(bool(s) for s in seen) if seen is not None else (True,) * len(labels)
        self.exact: dict[str, list[int]] = {}
        self.loose: dict[str, list[int]] = {}
        self.unprefixed: dict[str, list[int]] = {}
        prefix = normalised_label(shared_prefix(self.labels))
        for i, label in enumerate(self.labels):
            self.exact.setdefault(label, []).append(i)
            loose = normalised_label(label)
            self.loose.setdefault(loose, []).append(i)
            if prefix and loose.startswith(prefix) and len(loose) > len(prefix):
                self.unprefixed.setdefault(loose[len(prefix) :], []).append(i)

    def candidates(self, spec: str, *, only_seen: bool = False) -> tuple[int, ...]:
        """Indices into the labels that ``spec`` denotes (``#n``: only the n-th match); with
        ``only_seen`` the markers without any valid sample are left out."""
        match = _OCCURRENCE.match(spec)
        label, occurrence = (match["label"], int(match["n"])) if match else (spec, None)
        key = normalised_label(label)
        found = self.exact.get(label) or self.loose.get(key) or self.unprefixed.get(key) or []
        if occurrence is not None:
            found = [found[occurrence - 1]] if occurrence <= len(found) else []
        if only_seen:
            found = [i for i in found if self.seen[i]]
        return tuple(found)
