"""Marker sets as data: which of a lab's labels carry which body landmark, and which joint-centre
rules and segments the set supports; the plan a trial's labels allow.

A marker set is a small TOML file (read with the standard library's ``tomllib``). The built-in
sets ship in ``comfusion.anthropometry/markersets/``; a lab with its own labels copies one and
edits it. The format (documented in full at the top of ``plugin-gait-fullbody.toml``)::

    name = "my-lab-fullbody"
    description = "one line shown in messages"
    model = ["full", "lower+hat"]   # alternatives, first served wins (or one string)
    other_labels = ["RBAK"]         # labels of the protocol no rule uses (count in detection)
    [rules]
    hip = ["harrington", "davis"]   # hip-joint-centre rules the set supports, default first
    knee = ["midpoint", "chord"]    # per side, the first rule whose landmarks are present
    ...
    [landmarks]
    LASI = "L_ASIS"                   # the lab's label for the landmark
    SACR = ["SACR", ["LPSI", "RPSI"]] # alternatives, first present wins; an inner list means the
                                      # centroid of those markers
    LKNM = "LKNE#2"                   # '#n': the n-th marker with that label (duplicate labels)

Landmarks are the canonical names of :data:`LANDMARKS` (documented, with the rules that use
them, in ``anthropometry/markersets/LANDMARKS.md``); rules and what each needs are
:data:`RULES`. Label matching (case, separators, subject prefixes) is :mod:`.labels`.

:meth:`MarkerSet.plan` resolves a set against a trial's labels: the model, one rule per joint
and side (the first alternative whose landmarks are all present and seen), the labels of every
landmark used, and a line for each fallback. :func:`detect_markerset` picks, among the built-in
sets a trial serves completely, the most specific: a full body before a lower body, then the
set that recognises most of the trial's labels, then the fewest fallbacks, then the order of
:data:`BUILTIN_MARKERSETS`.

No units or frames: a marker set is labels and rules. May import: the standard library,
:mod:`.labels`, :mod:`.tables` (the packaged data folder), ``comfusion.errors``.
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from comfusion.body.labels import LabelIndex
from comfusion.body.tables import data_folder
from comfusion.errors import ComfusionError

__all__ = [
    "BUILTIN_MARKERSETS",
    "LANDMARKS",
    "LANDMARK_SEGMENT",
    "MODELS",
    "RULES",
    "SEGMENT_NEIGHBOURS",
    "Coverage",
    "MarkerSet",
    "Plan",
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
    "cgm2",
    "helen-hayes",
    "davis-bts",
    "ior-fullbody",
    "codamotion-gait",
    "anatomical-landmarks",
    "clusters",
)

MODELS: tuple[str, ...] = ("full", "lower+hat")

_AXIAL = {
    "C7": "spinous process of the 7th cervical vertebra",
    "T10": "spinous process of the 10th thoracic vertebra",
    "CLAV": "jugular (suprasternal) notch",
    "STRN": "xiphoid process of the sternum",
    "SACR": "sacrum, midway between the posterior superior iliac spines",
}
_SIDED = {
    "FHD": "front head marker, over the temple",
    "BHD": "back head marker, level with the front ones",
    "SHO": "acromion (acromio-clavicular joint)",
    "ELB": "lateral humeral epicondyle",
    "ELM": "medial humeral epicondyle",
    "WRA": "radial (thumb) side of the wrist: wrist-bar end or radial styloid",
    "WRB": "ulnar (little-finger) side of the wrist: wrist-bar end or ulnar styloid",
    "WRI": "single dorsal wrist marker, between the styloids",
    "FIN": "dorsum of the hand, proximal to the 2nd metacarpal head",
    "MH2": "head of the 2nd metacarpal",
    "MH5": "head of the 5th metacarpal",
    "ASI": "anterior superior iliac spine",
    "THI": "lateral thigh wand or thigh-cluster marker (orientation only)",
    "KNE": "lateral femoral epicondyle",
    "KNM": "medial femoral epicondyle",
    "TIB": "lateral shank wand or shank-cluster marker (orientation only)",
    "ANK": "lateral malleolus",
    "ANM": "medial malleolus",
    "HEE": "calcaneus (posterior heel)",
    "TOE": "forefoot: 2nd metatarsal head, or the 1st and 5th heads' midpoint",
}
#: Canonical landmark names and what each marks (left and right for the sided ones).
LANDMARKS: Mapping[str, str] = MappingProxyType(
    {
        **_AXIAL,
        **{
            f"{side}{key}": f"{word} {text}"
            for key, text in _SIDED.items()
            for side, word in (("L", "left"), ("R", "right"))
        },
    }
)

_SIDED_SEGMENT = {
    "FHD": "head_neck", "BHD": "head_neck", "SHO": "torso",
    "ELB": "arm", "ELM": "arm", "WRA": "forearm", "WRB": "forearm", "WRI": "forearm",
    "FIN": "hand", "MH2": "hand", "MH5": "hand", "ASI": "pelvis",
    "THI": "thigh", "KNE": "thigh", "KNM": "thigh", "TIB": "leg", "ANK": "leg", "ANM": "leg",
    "HEE": "foot", "TOE": "foot",
}  # fmt: skip
#: The bone each landmark moves with (the acromion with the thorax: it follows the shoulder
#: girdle, not the humerus), named as the Dumas segments (``thigh_l``): the rigid clusters of gap
#: reconstruction (:mod:`comfusion.body.reconstruction`).
LANDMARK_SEGMENT: Mapping[str, str] = MappingProxyType(
    {
        "C7": "torso", "T10": "torso", "CLAV": "torso", "STRN": "torso", "SACR": "pelvis",
        **{
            f"{side}{key}": segment if segment in ("head_neck", "torso", "pelvis")
            else f"{segment}_{side.lower()}"
            for key, segment in _SIDED_SEGMENT.items()
            for side in "LR"
        },
    }
)  # fmt: skip
#: Segments joined to each one by a joint: markers near the joint axis (epicondyles, malleoli)
#: keep their distance to the neighbour's markers, which stand in when a segment has fewer than
#: three markers seen.
SEGMENT_NEIGHBOURS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "head_neck": ("torso",),
        "torso": ("head_neck", "pelvis"),
        "pelvis": ("torso",),
        **{
            f"{segment}_{s}": tuple(f"{n}_{s}" if n not in ("torso", "pelvis") else n for n in nb)
            for segment, nb in {
                "arm": ("torso", "forearm"), "forearm": ("arm", "hand"), "hand": ("forearm",),
                "thigh": ("leg", "pelvis"), "leg": ("thigh", "foot"), "foot": ("leg",),
            }.items()
            for s in "lr"
        },
    }
)  # fmt: skip

#: Joint rules and the (unprefixed, per-side) landmarks each needs; "hat" is axial.
RULES: Mapping[str, Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        "knee": {"chord": ("THI", "KNE"), "midpoint": ("KNE", "KNM")},
        "ankle": {"chord": ("TIB", "ANK"), "midpoint": ("ANK", "ANM"), "foot": ("HEE", "TOE")},
        "foot": {"heel": ("HEE", "TOE"), "toe": ("TOE",)},
        "elbow": {"chord": ("ELB",), "midpoint": ("ELB", "ELM")},
        "wrist": {"bar": ("WRA", "WRB"), "styloids": ("WRA", "WRB"), "marker": ("WRI",)},
        "hand": {"chord": ("FIN",), "metacarpals": ("MH2", "MH5"), "forearm": ()},
        "hat": {"shoulders": ("LSHO", "RSHO"), "thorax": ("C7", "CLAV"), "pelvis": ()},
    }
)
_HIPS = ("harrington", "davis")
_DEFAULT_RULES = {
    "knee": ("chord",),
    "ankle": ("chord",),
    "foot": ("heel",),
    "elbow": ("chord",),
    "wrist": ("bar",),
    "hand": ("chord",),
    "hat": ("shoulders",),
}
_LEG_JOINTS = ("knee", "ankle", "foot")
_ARM_JOINTS = ("elbow", "wrist", "hand")
_PELVIS = ("LASI", "RASI", "SACR")
_HEAD_TRUNK = ("LFHD", "RFHD", "LBHD", "RBHD", "C7", "T10", "CLAV", "STRN")
_DIR = "markersets"
# What a fallback means, one line each ({side}: "left"/"right"); the preferred rule needs no line.
_FALLBACK_TEXT = {
    ("knee", "chord"): "{side} knee: no medial epicondyle marker; chord rule with the thigh "
    "wand/cluster and the knee width",
    ("knee", "midpoint"): "{side} knee: no thigh wand; midpoint of the epicondyle markers",
    ("ankle", "chord"): "{side} ankle: no medial malleolus marker; chord rule with the shank "
    "wand/cluster and the ankle width",
    ("ankle", "midpoint"): "{side} ankle: no shank wand; midpoint of the malleolus markers",
    ("ankle", "foot"): "{side} ankle: no malleolus marker; ankle centre from the heel and "
    "forefoot markers (comfusion.body.joints.ANKLE_IN_FOOT)",
    ("foot", "toe"): "{side} foot: no heel marker; foot axis from the ankle centre to the "
    "forefoot marker turned up by the foot geometry of comfusion.body.joints.ANKLE_IN_FOOT",
    ("elbow", "chord"): "{side} elbow: no medial epicondyle marker; Plug-in Gait chord rule",
    ("elbow", "midpoint"): "{side} elbow: midpoint of the epicondyle markers",
    ("wrist", "marker"): "{side} wrist: one wrist marker; the wrist centre is taken at it",
    ("wrist", "styloids"): "{side} wrist: midpoint of the styloid markers",
    ("hand", "metacarpals"): "{side} hand: midpoint of the 2nd and 5th metacarpal heads",
    ("hand", "forearm"): "{side} hand: no hand marker; the hand continues the forearm "
    "(comfusion.body.joints.HAND_FOREARM_RATIO)",
    ("hat", "thorax"): "HAT: no shoulder markers; axis and size from C7 and the jugular notch",
    ("hat", "pelvis"): "HAT: no shoulder or thorax markers; kept upright along the lab "
    "vertical, sized by the thigh + shank length",
    ("hat", "shoulders"): "HAT: axis and size from the shoulder markers",
}


@dataclass(frozen=True)
class Plan:
    """A marker set resolved against a trial's labels.

    ``model`` is the model used; ``rules`` maps ``"knee"``, ``"ankle"``, ``"foot"``,
    ``"elbow"``, ``"wrist"``, ``"hand"`` prefixed by the side (``"Lknee"``) and ``"hat"`` to the
    rule chosen; ``landmarks`` maps every landmark the plan needs to the label specifications
    that serve it (one, or several for a centroid); ``checks`` the other landmarks the trial
    serves (no rule needs them; the sanity rules use them); ``fallbacks`` has one line per rule
    or model that is not the set's first choice; ``recognised`` counts the trial's labels the set
    knows.
    """

    markerset: MarkerSet
    model: str
    rules: Mapping[str, str]
    landmarks: Mapping[str, tuple[str, ...]]
    fallbacks: tuple[str, ...]
    recognised: int
    checks: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def rule(self, joint: str, side: str = "") -> str | None:
        """The rule of ``joint`` on ``side`` ("L", "R"; "" for the HAT); None when unused."""
        return self.rules.get(side + joint)

    @property
    def hat(self) -> str | None:
        """The HAT rule (lower+hat model), else None."""
        return self.rules.get("hat")

    @property
    def segments(self) -> tuple[str, ...]:
        """Segments of the plan's model (see :meth:`MarkerSet.segments_of`)."""
        return MarkerSet.segments_of(self.model)


@dataclass(frozen=True)
class MarkerSet:
    """A marker set: the lab labels of each landmark, the rules and the models they support.

    ``landmarks`` maps a landmark name to its alternatives in order of preference; each
    alternative is a tuple of label specifications (one label, or several whose centroid is the
    landmark; a specification may end in ``#n`` to pick the n-th marker with that label).
    ``models`` and each entry of ``rules`` list alternatives, first preferred; ``hip`` the
    supported hip rules, the first the default.
    """

    name: str
    description: str
    models: tuple[str, ...]
    hip: tuple[str, ...]
    rules: Mapping[str, tuple[str, ...]] = field(hash=False)
    landmarks: Mapping[str, tuple[tuple[str, ...], ...]] = field(hash=False)
    other_labels: tuple[str, ...] = ()
    source: str = "builtin"

    @property
    def model(self) -> str:
        """The preferred model."""
        return self.models[0]

    @property
    def knee(self) -> str:
        """The preferred knee rule (likewise :attr:`ankle`, :attr:`hat`)."""
        return self.rules["knee"][0]

    @property
    def ankle(self) -> str:
        return self.rules["ankle"][0]

    @property
    def hat(self) -> str | None:
        return self.rules["hat"][0] if "lower+hat" in self.models else None

    @staticmethod
    def segments_of(model: str) -> tuple[str, ...]:
        """Segments of ``model``, named as for the Dumas table (de Leva: ``trunk`` replaces
        ``torso`` and ``pelvis`` in the full model, and the HAT carries the pelvis)."""
        limbs = ("thigh", "leg", "foot")
        if model == "full":
            limbs = ("arm", "forearm", "hand", *limbs)
            axial = ("head_neck", "torso", "pelvis")
        else:
            axial = ("hat", "pelvis")
        return axial + tuple(f"{limb}_{side}" for limb in limbs for side in "lr")

    @property
    def segments(self) -> tuple[str, ...]:
        """Segments of the preferred model."""
        return self.segments_of(self.model)

    @property
    def required_landmarks(self) -> tuple[str, ...]:
        """Landmarks the preferred model and rules need, in a stable order."""
        return _needs(self.model, {j: alts[0] for j, alts in self.rules.items()})

    def plan(self, labels: Sequence[str], seen: Sequence[bool] | None = None) -> Plan | Coverage:
        """The :class:`Plan` for a trial's ``labels`` (``seen``: markers with a valid sample),
        or, when some model need is not served, the :class:`Coverage` saying what is missing."""
        index = LabelIndex(labels, seen)
        served = self._served(index)
        shortest: tuple[str, ...] | None = None
        for rank, model in enumerate(self.models):
            rules, fallbacks, missing = self._choose_rules(model, served)
            if rank and not missing:
                fallbacks.insert(
                    0, f"model {model}: the set's {self.models[0]} model is not served"
                )
            if missing:
                if shortest is None or len(missing) < len(shortest):
                    shortest = missing
                continue
            needed = _needs(model, rules)
            chosen = {landmark: served[landmark] for landmark in needed}
            others = {k: v for k, v in served.items() if k not in chosen}
            return Plan(
                markerset=self,
                model=model,
                rules=MappingProxyType(rules),
                landmarks=MappingProxyType(chosen),
                fallbacks=tuple(fallbacks),
                recognised=self._recognised(index, served),
                checks=MappingProxyType(others),
            )
        return Coverage(self.name, False, tuple(self._meaning(m, index) for m in shortest or ()))

    def _served(self, index: LabelIndex) -> dict[str, tuple[str, ...]]:
        """Each landmark with its first alternative whose markers are all present and seen."""
        served: dict[str, tuple[str, ...]] = {}
        for landmark, alternatives in self.landmarks.items():
            for alternative in alternatives:
                if all(index.candidates(spec, only_seen=True) for spec in alternative):
                    served[landmark] = alternative
                    break
        return served

    def _choose_rules(
        self, model: str, served: Mapping[str, tuple[str, ...]]
    ) -> tuple[dict[str, str], list[str], tuple[str, ...]]:
        """Per joint and side the first rule whose landmarks are served; the fallback lines and
        the landmarks missing for ``model`` (for unserved joints: those the preferred rule
        needs)."""
        rules: dict[str, str] = {}
        fell_back: dict[tuple[str, str], list[str]] = {}  # (joint, rule) -> sides
        missing: list[str] = []
        fixed = list(_PELVIS)
        if model == "full":
            fixed += [*_HEAD_TRUNK, "LSHO", "RSHO"]
        missing += [m for m in fixed if m not in served]
        for joint, sides in _joints(model):
            for side in sides:
                options = []
                for rule in self.rules[joint]:
                    needs = [side + n for n in RULES[joint][rule]]
                    options.append((rule, [n for n in needs if n not in served]))
                usable = [rule for rule, lacking in options if not lacking]
                if usable:
                    rules[side + joint] = usable[0]
                    if usable[0] != self.rules[joint][0]:
                        fell_back.setdefault((joint, usable[0]), []).append(side)
                else:  # name what the set's preferred rule needs
                    missing += options[0][1]
        # One line per fallback, both sides together ("left and right knee: ...").
        words = {("L",): "left", ("R",): "right", ("L", "R"): "left and right", ("",): ""}
        fallbacks = [
            _FALLBACK_TEXT[key].format(side=words[tuple(sides)]) for key, sides in fell_back.items()
        ]
        return rules, fallbacks, tuple(dict.fromkeys(missing))

    def _recognised(self, index: LabelIndex, served: Mapping[str, tuple[str, ...]]) -> int:
        """How many of the trial's markers this set knows (served landmarks, other labels)."""
        known: set[int] = set()
        for alternative in served.values():
            for spec in alternative:
                known.update(index.candidates(spec, only_seen=True))
        for label in self.other_labels:
            known.update(index.candidates(label))
        return len(known)

    def _meaning(self, landmark: str, index: LabelIndex) -> str:
        """``left anterior superior iliac spine (LASI)``: what a landmark marks and its labels;
        ``...: no valid frame`` when its labels are there but their markers never seen."""
        text = f"{LANDMARKS.get(landmark, landmark)} ({self.describe(landmark)})"
        present = any(
            all(index.candidates(spec) for spec in alternative)
            for alternative in self.landmarks.get(landmark, ())
        )
        return f"{text}: no valid frame" if present else text

    def resolve(self, labels: Sequence[str]) -> dict[str, tuple[str, ...]]:
        """For each landmark served by ``labels``, the label specifications of the first
        alternative whose labels are all present (landmarks not served are left out)."""
        return self._served(LabelIndex(labels))

    def missing(self, labels: Sequence[str]) -> tuple[str, ...]:
        """What ``labels`` lack for this set, each landmark by its meaning and accepted labels
        (empty when the set is served)."""
        plan = self.plan(labels)
        return () if isinstance(plan, Plan) else plan.missing

    def describe(self, landmark: str) -> str:
        """The accepted labels of one landmark, e.g. ``"SACR|LPSI+RPSI"``."""
        alternatives = self.landmarks.get(landmark, ())
        if not alternatives:
            return f"{landmark} (not mapped)"
        return "|".join("+".join(alternative) for alternative in alternatives)


@dataclass(frozen=True)
class Coverage:
    """How far a set of labels serves one marker set: ``missing`` names each absent landmark by
    its meaning and accepted labels; ``model`` the model served (None when incomplete),
    ``fallbacks`` the rules used in place of the set's first choices, ``recognised`` how many of
    the labels the set knows."""

    name: str
    complete: bool
    missing: tuple[str, ...]
    model: str | None = None
    fallbacks: tuple[str, ...] = ()
    recognised: int = 0


def _joints(model: str) -> list[tuple[str, tuple[str, ...]]]:
    """The joints whose rule is chosen for ``model``, with their sides."""
    sided = list(_LEG_JOINTS) + (list(_ARM_JOINTS) if model == "full" else [])
    joints = [(joint, ("L", "R")) for joint in sided]
    if model != "full":
        joints.append(("hat", ("",)))
    return joints


def _needs(model: str, rules: Mapping[str, str]) -> tuple[str, ...]:
    """Landmarks ``model`` needs with ``rules`` (keys "knee" or "Lknee"; either works)."""
    needed: list[str] = list(_PELVIS)
    if model == "full":
        needed += [*_HEAD_TRUNK, "LSHO", "RSHO"]
    for joint, sides in _joints(model):
        for side in sides:
            rule = rules.get(side + joint) or rules.get(joint)
            needed += [side + n for n in RULES[joint][rule]]
    return tuple(dict.fromkeys(needed))


def label_candidates(labels: Sequence[str], spec: str) -> tuple[int, ...]:
    """Indices into ``labels`` that a label specification can denote (see :mod:`.labels`).

    Exact matches first; then ignoring case, separators and a ``Subject:`` prefix; then after a
    prefix most labels share. ``"LKNE#2"`` denotes only the second of the matches.
    """
    return LabelIndex(labels).candidates(spec)


def parse_markerset(text: str, source: str = "<string>") -> MarkerSet:
    """Parse and validate marker-set TOML; ComfusionError naming ``source`` on any defect."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ComfusionError(f"marker set {source}: not valid TOML ({error})") from None

    def fail(cause: str) -> ComfusionError:
        return ComfusionError(f"marker set {source}: {cause}")

    known = {"name", "description", "model", "rules", "landmarks", "other_labels"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise fail(f"unknown keys {', '.join(unknown)}")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise fail("'name' must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise fail("'description' must be a string")
    models = _choice_list(data.get("model"), MODELS, "'model'", fail)
    rules, hip = _parse_rules(data.get("rules", {}), models, fail)
    other = data.get("other_labels", [])
    if not isinstance(other, list) or not all(isinstance(x, str) and x.strip() for x in other):
        raise fail("'other_labels' must be a list of labels")

    table = data.get("landmarks")
    if not isinstance(table, dict) or not table:
        raise fail("[landmarks] must be a non-empty table")
    landmarks: dict[str, tuple[tuple[str, ...], ...]] = {}
    for landmark, value in table.items():
        if landmark not in LANDMARKS:
            raise fail(
                f"unknown landmark {landmark!r}; the landmarks are listed in "
                "anthropometry/markersets/LANDMARKS.md"
            )
        landmarks[landmark] = _alternatives(
            value, lambda cause, lm=landmark: fail(f"{lm}: {cause}")
        )

    markerset = MarkerSet(
        name=name.strip(),
        description=" ".join(description.split()),
        models=models,
        hip=hip,
        rules=MappingProxyType(rules),
        landmarks=MappingProxyType(landmarks),
        other_labels=tuple(x.strip() for x in other),
        source=source,
    )
    everything = dict.fromkeys(landmarks, ("",))
    for model in models:
        _, _, unmapped = markerset._choose_rules(model, everything)
        if unmapped:
            raise fail(
                f"model {model!r} with these rules needs landmarks that are not mapped: "
                + ", ".join(unmapped)
            )
    return markerset


def _choice_list(value: object, choices: Sequence[str], what: str, fail) -> tuple[str, ...]:
    """A string or non-empty list of strings from ``choices``, as a tuple without repeats."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items or any(v not in choices for v in items):
        raise fail(f"{what} must be one of {', '.join(choices)} or a list of them, got {value!r}")
    return tuple(dict.fromkeys(items))


def _parse_rules(
    rules: object, models: tuple[str, ...], fail
) -> tuple[dict[str, tuple[str, ...]], tuple[str, ...]]:
    """The [rules] table: every joint's alternatives (defaults filled in) and the hip rules."""
    if not isinstance(rules, dict):
        raise fail("[rules] must be a table")
    unknown = sorted(set(rules) - {"hip", *RULES})
    if unknown:
        raise fail(f"unknown rules {', '.join(unknown)}")
    hip = _choice_list(rules.get("hip", list(_HIPS)), _HIPS, "rules.hip", fail)
    if "hat" in rules and "lower+hat" not in models:
        raise fail("rules.hat applies to model 'lower+hat' only")
    chosen = {}
    for joint, choices in RULES.items():
        value = rules.get(joint, list(_DEFAULT_RULES[joint]))
        chosen[joint] = _choice_list(value, tuple(choices), f"rules.{joint}", fail)
    return chosen, hip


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


def markerset_coverage(labels: Iterable[str], seen: Sequence[bool] | None = None) -> list[Coverage]:
    """How far ``labels`` (e.g. ``trial.labels``; ``seen``: which have a valid sample) serve each
    built-in set, in BUILTIN order: complete or not, what is missing, the model and fallbacks."""
    labels = tuple(labels)
    result = []
    for name in BUILTIN_MARKERSETS:
        plan = load_markerset(name).plan(labels, seen)
        if isinstance(plan, Plan):
            plan = Coverage(name, True, (), plan.model, plan.fallbacks, plan.recognised)
        result.append(plan)
    return result


def detect_markerset(labels: Iterable[str], seen: Sequence[bool] | None = None) -> MarkerSet:
    """The most specific built-in set that ``labels`` serve completely (see the module
    docstring for the order); ComfusionError naming the closest set and what it lacks, by
    anatomical meaning, when none is served."""
    coverage = markerset_coverage(labels, seen)
    complete = [(i, c) for i, c in enumerate(coverage) if c.complete]
    if complete:
        best = min(
            complete,
            key=lambda item: (
                item[1].model != "full",
                -item[1].recognised,
                len(item[1].fallbacks),
                item[0],
            ),
        )[1]
        return load_markerset(best.name)
    closest = min(coverage, key=lambda c: len(c.missing))
    shown = ", ".join(closest.missing[:8])
    more = f" and {len(closest.missing) - 8} more" if len(closest.missing) > 8 else ""
    raise ComfusionError(
        f"no built-in marker set matches the trial's labels; the closest, {closest.name!r}, "
        f"lacks the {shown}{more}; write a marker-set .toml file for these labels "
        "(see anthropometry/markersets/LANDMARKS.md) and pass it as the marker set"
    )
