"""Marker sets as data: which of a lab's labels carry which body landmark, and which joint-centre
rules and segments the set supports.

A marker set is a small TOML file (read with the standard library's ``tomllib``). The built-in
sets and a documented example ship in ``comfusion.anthropometry/markersets/``; a lab with its own
labels copies one and edits it. The format::

    name = "my-lab-fullbody"
    description = "one line shown in messages"
    model = "full"            # "full": the whole body (15 Dumas / 14 de Leva segments)
                              # "lower+hat": pelvis, legs and ONE head-arms-trunk segment (HAT)
    [rules]
    hip = ["harrington", "davis"]  # hip-joint-centre rules the set supports, default first
    knee = "chord"            # "chord": PiG chord function with the THI wand marker
                              # "midpoint": between the lateral KNE and the medial KNM marker
    ankle = "chord"           # "chord" (TIB wand) or "midpoint" (ANK and the medial ANM marker)
    hat = "shoulders"         # lower+hat only: HAT axis from the lumbar joint centre to the
                              # mid-shoulder markers ("shoulders") or kept upright ("pelvis")
    [landmarks]
    LASI = "L_ASIS"                   # the lab's label for the landmark
    SACR = ["SACR", ["LPSI", "RPSI"]] # alternatives, first present wins; an inner list means the
                                      # centroid of those markers
    LKNM = "LKNE#2"                   # '#n': the n-th marker with that label (duplicate labels)

Labels match exactly, else ignoring a ``Subject:`` prefix and letter case. Among several markers
that carry the same label (and no ``#n``), the body model takes the one with the fewest gaps.

Landmark names are the Vicon Plug-in Gait labels (see :data:`LANDMARKS`), plus medial knee and
ankle markers for the ``midpoint`` rules. No units or frames: a marker set is labels and rules.

May import: the standard library, :mod:`.tables` (the packaged data folder), ``comfusion.errors``.
"""

from __future__ import annotations

import functools
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from comfusion.body.tables import data_folder
from comfusion.errors import ComfusionError

__all__ = [
    "BUILTIN_MARKERSETS",
    "LANDMARKS",
    "MODELS",
    "Coverage",
    "MarkerSet",
    "detect_markerset",
    "label_candidates",
    "load_markerset",
    "markerset_coverage",
    "parse_markerset",
]

#: Built-in marker sets, in the order :func:`detect_markerset` prefers them on a tie.
BUILTIN_MARKERSETS: tuple[str, ...] = (
    "plugin-gait-fullbody",
    "plugin-gait-lowerbody",
    "helen-hayes",
)

MODELS: tuple[str, ...] = ("full", "lower+hat")

_SIDED = {
    "FHD": "front head marker, over the temple",
    "BHD": "back head marker",
    "SHO": "acromio-clavicular joint",
    "ELB": "lateral humeral epicondyle",
    "WRA": "wrist bar, radial (thumb) side",
    "WRB": "wrist bar, ulnar (little-finger) side",
    "FIN": "dorsum of the hand, proximal to the 2nd metacarpal head",
    "ASI": "anterior superior iliac spine",
    "THI": "lateral thigh wand, in the plane of hip centre, knee centre and knee axis",
    "KNE": "lateral femoral epicondyle",
    "KNM": "medial femoral epicondyle",
    "TIB": "lateral shank wand, in the plane of knee centre, ankle centre and ankle axis",
    "ANK": "lateral malleolus",
    "ANM": "medial malleolus",
    "HEE": "calcaneus, at the height of the toe marker",
    "TOE": "dorsum over the 2nd metatarsal head",
}
#: Canonical landmark names and what each marks (left and right for the sided ones).
LANDMARKS: Mapping[str, str] = MappingProxyType(
    {
        "C7": "spinous process of the 7th cervical vertebra",
        "T10": "spinous process of the 10th thoracic vertebra",
        "CLAV": "jugular notch (suprasternale)",
        "STRN": "xiphoid process",
        "SACR": "midway between the posterior superior iliac spines",
        **{
            f"{side}{key}": f"{word} {text}"
            for key, text in _SIDED.items()
            for side, word in (("L", "left"), ("R", "right"))
        },
    }
)

_RULE_CHOICES = {
    "hip": ("harrington", "davis"),
    "knee": ("chord", "midpoint"),
    "ankle": ("chord", "midpoint"),
    "hat": ("shoulders", "pelvis"),
}
_DIR = "markersets"
_OCCURRENCE = re.compile(r"^(?P<label>.*?)#(?P<n>[1-9][0-9]*)$")

# Landmarks every model needs, per side where sided.
_PELVIS = ("LASI", "RASI", "SACR")
_LEG = ("KNE", "ANK", "HEE", "TOE")
_HEAD_TRUNK = ("LFHD", "RFHD", "LBHD", "RBHD", "C7", "T10", "CLAV", "STRN")
_ARM = ("SHO", "ELB", "WRA", "WRB", "FIN")


@dataclass(frozen=True)
class MarkerSet:
    """A marker set: the lab labels of each landmark, the rules and the model they support.

    ``landmarks`` maps a landmark name to its alternatives in order of preference; each
    alternative is a tuple of label specifications (one label, or several whose centroid is the
    landmark; a specification may end in ``#n`` to pick the n-th marker with that label).
    """

    name: str
    description: str
    model: str
    hip: tuple[str, ...]
    knee: str
    ankle: str
    hat: str | None
    landmarks: Mapping[str, tuple[tuple[str, ...], ...]] = field(hash=False)
    source: str = "builtin"

    @property
    def required_landmarks(self) -> tuple[str, ...]:
        """Landmarks the model and rules of this set need, in a stable order."""
        needed: list[str] = list(_PELVIS)
        leg = list(_LEG)
        leg += ["THI"] if self.knee == "chord" else ["KNM"]
        leg += ["TIB"] if self.ankle == "chord" else ["ANM"]
        needed += [side + key for side in "LR" for key in leg]
        if self.model == "full":
            needed += list(_HEAD_TRUNK)
            needed += [side + key for side in "LR" for key in _ARM]
        elif self.hat == "shoulders":
            needed += ["LSHO", "RSHO"]
        return tuple(needed)

    @property
    def segments(self) -> tuple[str, ...]:
        """Segments this set supports, named as for the Dumas table (de Leva: ``trunk`` replaces
        ``torso`` and ``pelvis`` in the full model, and the HAT carries the pelvis)."""
        limbs = ("thigh", "leg", "foot")
        if self.model == "full":
            limbs = ("arm", "forearm", "hand", *limbs)
            axial = ("head_neck", "torso", "pelvis")
        else:
            axial = ("hat", "pelvis")
        return axial + tuple(f"{limb}_{side}" for limb in limbs for side in "lr")

    def resolve(self, labels: Sequence[str]) -> dict[str, tuple[str, ...]]:
        """For each landmark served by ``labels``, the label specifications of the first
        alternative whose labels are all present (landmarks not served are left out)."""
        index = _LabelIndex(labels)
        chosen: dict[str, tuple[str, ...]] = {}
        for landmark, alternatives in self.landmarks.items():
            for alternative in alternatives:
                if all(index.candidates(spec) for spec in alternative):
                    chosen[landmark] = alternative
                    break
        return chosen

    def missing(self, labels: Sequence[str]) -> tuple[str, ...]:
        """Required landmarks ``labels`` cannot serve, each shown as its accepted labels
        (``"SACR|LPSI+RPSI"``: SACR, or LPSI and RPSI)."""
        served = self.resolve(labels)
        return tuple(
            self.describe(landmark)
            for landmark in self.required_landmarks
            if landmark not in served
        )

    def describe(self, landmark: str) -> str:
        """The accepted labels of one landmark, e.g. ``"SACR|LPSI+RPSI"``."""
        alternatives = self.landmarks.get(landmark, ())
        if not alternatives:
            return f"{landmark} (not mapped)"
        return "|".join("+".join(alternative) for alternative in alternatives)


@dataclass(frozen=True)
class Coverage:
    """How far a set of labels serves one marker set."""

    name: str
    complete: bool
    missing: tuple[str, ...]


def label_candidates(labels: Sequence[str], spec: str) -> tuple[int, ...]:
    """Indices into ``labels`` that a label specification can denote.

    Exact matches first; if there are none, matches ignoring a ``Subject:`` prefix and letter
    case. ``"LKNE#2"`` denotes only the second of the matches (empty if there are fewer).
    """
    return _LabelIndex(labels).candidates(spec)


class _LabelIndex:
    """Label look-up with the matching rules of the module docstring."""

    def __init__(self, labels: Sequence[str]) -> None:
        self.exact: dict[str, list[int]] = {}
        self.loose: dict[str, list[int]] = {}
        for i, label in enumerate(labels):
            self.exact.setdefault(label, []).append(i)
            self.loose.setdefault(_loose(label), []).append(i)

    def candidates(self, spec: str) -> tuple[int, ...]:
        match = _OCCURRENCE.match(spec)
        label, occurrence = (match["label"], int(match["n"])) if match else (spec, None)
        found = self.exact.get(label) or self.loose.get(_loose(label)) or []
        if occurrence is None:
            return tuple(found)
        return (found[occurrence - 1],) if occurrence <= len(found) else ()


def _loose(label: str) -> str:
    return label.rsplit(":", 1)[-1].strip().casefold()


def parse_markerset(text: str, source: str = "<string>") -> MarkerSet:
    """Parse and validate marker-set TOML; ComfusionError naming ``source`` on any defect."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ComfusionError(f"marker set {source}: not valid TOML ({error})") from None

    def fail(cause: str) -> ComfusionError:
        return ComfusionError(f"marker set {source}: {cause}")

    unknown = sorted(set(data) - {"name", "description", "model", "rules", "landmarks"})
    if unknown:
        raise fail(f"unknown keys {', '.join(unknown)}")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise fail("'name' must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise fail("'description' must be a string")
    model = data.get("model")
    if model not in MODELS:
        raise fail(f"'model' must be one of {', '.join(MODELS)}, got {model!r}")

    rules = data.get("rules", {})
    if not isinstance(rules, dict):
        raise fail("[rules] must be a table")
    unknown = sorted(set(rules) - set(_RULE_CHOICES))
    if unknown:
        raise fail(f"unknown rules {', '.join(unknown)}")
    hip = rules.get("hip", ["harrington", "davis"])
    hip = [hip] if isinstance(hip, str) else hip
    if not isinstance(hip, list) or not hip or any(h not in _RULE_CHOICES["hip"] for h in hip):
        raise fail(f"rules.hip must list some of {', '.join(_RULE_CHOICES['hip'])}")
    chosen = {}
    for rule in ("knee", "ankle", "hat"):
        default = "chord" if rule != "hat" else ("shoulders" if model == "lower+hat" else None)
        value = rules.get(rule, default)
        if rule == "hat" and model == "full":
            if rule in rules:
                raise fail("rules.hat applies to model 'lower+hat' only")
            chosen[rule] = None
            continue
        if value not in _RULE_CHOICES[rule]:
            raise fail(f"rules.{rule} must be one of {', '.join(_RULE_CHOICES[rule])}")
        chosen[rule] = value

    table = data.get("landmarks")
    if not isinstance(table, dict) or not table:
        raise fail("[landmarks] must be a non-empty table")
    landmarks: dict[str, tuple[tuple[str, ...], ...]] = {}
    for landmark, value in table.items():
        if landmark not in LANDMARKS:
            raise fail(f"unknown landmark {landmark!r}; known: {', '.join(LANDMARKS)}")
        landmarks[landmark] = _alternatives(
            value, lambda cause, lm=landmark: fail(f"{lm}: {cause}")
        )

    markerset = MarkerSet(
        name=name.strip(),
        description=" ".join(description.split()),
        model=model,
        hip=tuple(dict.fromkeys(hip)),
        knee=chosen["knee"],
        ankle=chosen["ankle"],
        hat=chosen["hat"],
        landmarks=MappingProxyType(landmarks),
        source=source,
    )
    unmapped = [lm for lm in markerset.required_landmarks if lm not in landmarks]
    if unmapped:
        raise fail(
            f"model {model!r} with these rules needs landmarks that are not mapped: "
            + ", ".join(unmapped)
        )
    return markerset


def _alternatives(value: object, fail) -> tuple[tuple[str, ...], ...]:
    items = value if isinstance(value, list) else [value]
    if not items:
        raise fail("needs at least one label")
    alternatives = []
    for item in items:
        labels = item if isinstance(item, list) else [item]
        if not labels or not all(isinstance(x, str) and x.strip() for x in labels):
            raise fail("each alternative must be a label or a non-empty list of labels")
        alternatives.append(tuple(x.strip() for x in labels))
    return tuple(alternatives)


def load_markerset(name_or_path: str | Path | MarkerSet) -> MarkerSet:
    """A packaged marker set by name (``"plugin-gait-fullbody"``; any file stem in
    ``comfusion.anthropometry/markersets``), or a TOML file by path.

    A :class:`MarkerSet` passes through. ComfusionError for an unknown name, a missing file or an
    invalid definition.
    """
    if isinstance(name_or_path, MarkerSet):
        return name_or_path
    text = str(name_or_path)
    packaged = _packaged_names()
    if text in packaged:
        return _packaged(text)
    path = Path(text).expanduser()
    if path.suffix.lower() == ".toml" or path.exists():
        if not path.is_file():
            raise ComfusionError(f"marker set file {path} does not exist")
        try:
            content = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ComfusionError(f"marker set file {path} cannot be read ({error})") from None
        return parse_markerset(content, source=str(path))
    raise ComfusionError(
        f"unknown marker set {text!r}; built-in sets: {', '.join(BUILTIN_MARKERSETS)} "
        "(or give the path of a marker-set .toml file)"
    )


@functools.cache
def _packaged_names() -> frozenset[str]:
    folder = data_folder().joinpath(_DIR)
    return frozenset(
        entry.name[: -len(".toml")] for entry in folder.iterdir() if entry.name.endswith(".toml")
    )


@functools.cache
def _packaged(name: str) -> MarkerSet:
    resource = data_folder().joinpath(_DIR, f"{name}.toml")
    markerset = parse_markerset(resource.read_text(encoding="utf-8"), source=f"{name}.toml")
    if markerset.name != name:
        raise ComfusionError(f"packaged marker set {name}.toml declares name {markerset.name!r}")
    return markerset


def markerset_coverage(labels: Iterable[str]) -> list[Coverage]:
    """How far ``labels`` (e.g. ``trial.labels``) serve each built-in set, in BUILTIN order.

    Only the presence of labels is checked here; markers that are present but never seen are
    reported by :func:`comfusion.body.model.compute_kinematic_com`.
    """
    labels = tuple(labels)
    result = []
    for name in BUILTIN_MARKERSETS:
        missing = load_markerset(name).missing(labels)
        result.append(Coverage(name=name, complete=not missing, missing=missing))
    return result


def detect_markerset(labels: Iterable[str]) -> MarkerSet:
    """The most complete built-in set that ``labels`` serve (a full body before a lower body).

    ComfusionError naming the closest set and its missing labels when no built-in set is served.
    """
    coverage = markerset_coverage(labels)
    complete = [c for c in coverage if c.complete]
    if complete:
        # More segments first; BUILTIN order breaks ties (stable sort).
        best = sorted(complete, key=lambda c: -len(load_markerset(c.name).segments))[0]
        return load_markerset(best.name)
    closest = min(coverage, key=lambda c: len(c.missing))
    shown = ", ".join(closest.missing[:12])
    more = f" and {len(closest.missing) - 12} more" if len(closest.missing) > 12 else ""
    raise ComfusionError(
        f"no built-in marker set matches the trial's labels; the closest, {closest.name!r}, "
        f"lacks {shown}{more}; write a marker-set .toml file for these labels "
        "(see comfusion.body.markersets) and pass it as the marker set"
    )
