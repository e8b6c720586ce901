"""Anthropometric tables (Dumas et al. 2007, de Leva 1996) loaded from the packaged CSV files.

The numbers live in ``comfusion.anthropometry`` (``dumas2007.csv``, ``deleva1996.csv``; their
README gives columns, units and sources). Here they are parsed once, validated and exposed as
fractions: masses of the whole-body mass, CoM positions, radii and products of inertia of the
segment length, mean lengths in metres.

Frames. Dumas rows are given in the segment coordinate system (SCS) of the right side: X anterior,
Y superior/longitudinal (distal towards proximal), Z to the right, origin at ``proximal``. de Leva
rows carry a single CoM fraction along the line from ``proximal`` to ``distal``; their radii map
to (X = sagittal, Y = longitudinal, Z = transverse) axes and their products are zero.

May import: numpy, the standard library, ``comfusion.errors`` (no other module of
:mod:`comfusion.body`: every other one may import this).
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from decimal import Decimal, InvalidOperation
from importlib.resources import files
from importlib.resources.abc import Traversable
from types import MappingProxyType
from typing import Any

import numpy as np

from comfusion.errors import ComfusionError

__all__ = [
    "SEXES",
    "TABLE_NAMES",
    "AnthropometricTable",
    "SegmentRow",
    "data_folder",
    "format_table",
    "load_table",
    "table_as_dict",
]

TABLE_NAMES: tuple[str, ...] = ("dumas", "deleva")
SEXES: tuple[str, ...] = ("male", "female")
SIDES: tuple[str, ...] = ("right", "left")

_FILES = {"dumas": "dumas2007.csv", "deleva": "deleva1996.csv"}

_CITATIONS = {
    "dumas": (
        "Dumas R, Chèze L, Verriest J-P (2007) Adjustments to McConville et al. and Young et al. "
        "body segment inertial parameters. J Biomech 40(3):543-553, "
        "doi:10.1016/j.jbiomech.2006.02.013, Table 2; head & neck from the Corrigendum, "
        "J Biomech 40(7):1651-1652, doi:10.1016/j.jbiomech.2006.07.016."
    ),
    "deleva": (
        "de Leva P (1996) Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters. "
        "J Biomech 29(9):1223-1230, doi:10.1016/0021-9290(95)00178-6, Table 4."
    ),
}

_TITLES = {"dumas": "Dumas, Chèze & Verriest 2007", "deleva": "de Leva 1996"}

# The standard whole body, one side; limbs are counted on both sides.
_DEFAULT_SEGMENTS = {
    "dumas": ("head_neck", "torso", "arm", "forearm", "hand", "pelvis", "thigh", "leg", "foot"),
    "deleva": ("head_neck", "trunk", "upper_arm", "forearm", "hand", "thigh", "shank", "foot"),
}
_LIMBS = {
    "dumas": frozenset({"arm", "forearm", "hand", "thigh", "leg", "foot"}),
    "deleva": frozenset({"upper_arm", "forearm", "hand", "thigh", "shank", "foot"}),
}

# Every published row, in the canonical names of the contract; the loader insists on exactly these.
_CANONICAL_ROWS = {
    "dumas": frozenset(
        {
            *_DEFAULT_SEGMENTS["dumas"],
            "head_neck_original",
            "torso_alt",
            "hand_alt",
            "pelvis_alt",
            "foot_alt",
        }
    ),
    "deleva": frozenset(
        {
            *_DEFAULT_SEGMENTS["deleva"],
            "upper_trunk",
            "middle_trunk",
            "lower_trunk",
            "head_neck_alt_vert_cerv",
            "trunk_alt_cerv_midh",
            "trunk_alt_mids_midh",
            "upper_trunk_alt_cerv_xyph",
            "forearm_alt_ejc_styl",
            "hand_alt_wjc_dac3",
            "hand_alt_styl_dac3",
            "hand_alt_styl_met3",
            "shank_alt_kjc_ajc",
            "shank_alt_kjc_sphy",
        }
    ),
}

_TEXT_COLUMNS = ("sex", "segment", "alternative", "proximal", "distal", "length_definition")
_NUMBER_COLUMNS = {
    "dumas": (
        "mass_pct",
        "com_x_pct",
        "com_y_pct",
        "com_z_pct",
        "r_xx_pct",
        "r_yy_pct",
        "r_zz_pct",
        "p_xy_pct",
        "p_xz_pct",
        "p_yz_pct",
    ),
    "deleva": ("mass_pct", "com_pct", "r_sag_pct", "r_trans_pct", "r_long_pct"),
}
_EXTRA_TEXT_COLUMNS = {"dumas": ("superseded",), "deleva": ()}
_YES_NO = {"yes": True, "no": False}

# Mirror of a right-side quantity to the left side, with Z kept pointing right: z -> -z.
_MIRROR_VECTOR = np.array([1.0, 1.0, -1.0])
_MIRROR_TENSOR = np.outer(_MIRROR_VECTOR, _MIRROR_VECTOR)


@dataclass(frozen=True)
class SegmentRow:
    """One published row of a table (one sex, one segment definition), as fractions.

    ``com``, ``gyration`` and ``products`` are fractions of the segment length. ``products`` are
    signed tensor entries (xy, xz, yz): the entry of the normalised tensor is ``sign(p) * p**2``
    (Dumas "i" = negative); de Leva has none. ``mean_length_m`` is the mean length of the
    reference sample in metres. ``superseded`` marks a row kept only for reference (the Dumas head
    & neck as first published, replaced by the corrigendum).
    """

    segment: str
    proximal: str
    distal: str
    length_definition: str
    mass_fraction: float
    com: tuple[float, float, float]
    gyration: tuple[float, float, float]
    products: tuple[float, float, float]
    mean_length_m: float | None
    alternative: bool
    superseded: bool = False


@dataclass(frozen=True)
class AnthropometricTable:
    """A table for one sex: every published row by canonical name, and the default whole body.

    ``rows`` is read-only (the tables are cached and shared). ``bilateral_segments`` names the
    rows that exist on both sides (limbs, default or alternative); only these accept
    ``side="left"``.
    """

    name: str
    sex: str
    citation: str
    rows: Mapping[str, SegmentRow] = field(hash=False)
    default_segments: tuple[str, ...]
    bilateral_segments: frozenset[str] = frozenset()

    def row(self, segment: str) -> SegmentRow:
        """The row called ``segment``; ComfusionError listing the known names otherwise."""
        try:
            return self.rows[segment]
        except KeyError:
            known = ", ".join(self.rows)
            raise ComfusionError(
                f"unknown segment {segment!r} in table {self.name!r} ({self.sex}); "
                f"known segments: {known}"
            ) from None

    def mass_fraction_total(self) -> float:
        """Sum of the default segments' mass fractions, limbs counted twice (about 1.0)."""
        return math.fsum(
            self.rows[s].mass_fraction * (2 if s in self.bilateral_segments else 1)
            for s in self.default_segments
        )

    def inertia_tensor(
        self,
        segment: str,
        mass_kg: float | np.ndarray,
        length_m: float | np.ndarray,
        side: str = "right",
    ) -> np.ndarray:
        """Inertia tensor about the segment CoM in its SCS, kg·m².

        ``mass_kg`` (segment mass) and ``length_m`` broadcast together; scalars give shape (3, 3),
        arrays of shape (...) give (..., 3, 3). NaN inputs propagate. The normalised tensor has
        diagonal ``r**2`` and off-diagonal ``sign(p) * p**2``; the left side negates the xz and yz
        entries (its SCS keeps Z pointing to the right, so the mirror is z -> -z).
        """
        row = self.row(segment)
        mirror = self._mirror(segment, side)
        mass = _non_negative(mass_kg, "segment mass (kg)")
        length = _non_negative(length_m, "segment length (m)")
        radii = np.asarray(row.gyration)
        p_xy, p_xz, p_yz = (math.copysign(p * p, p) for p in row.products)
        unit = np.diag(radii**2)
        unit[0, 1] = unit[1, 0] = p_xy
        unit[0, 2] = unit[2, 0] = p_xz
        unit[1, 2] = unit[2, 1] = p_yz
        if mirror:
            unit = unit * _MIRROR_TENSOR
        scale = mass * length**2
        return scale[..., None, None] * unit

    def com_in_scs(
        self, segment: str, length_m: float | np.ndarray, side: str = "right"
    ) -> np.ndarray:
        """CoM position in the SCS, metres, from the origin ``proximal``.

        Dumas: (x, y, z) in the SCS, z negated for the left side. de Leva: ``(0, f*L, 0)`` where
        the second axis is the line from ``proximal`` to ``distal``. ``length_m`` of shape (...)
        gives (..., 3); NaN propagates.
        """
        row = self.row(segment)
        mirror = self._mirror(segment, side)
        length = _non_negative(length_m, "segment length (m)")
        com = np.asarray(row.com) * (_MIRROR_VECTOR if mirror else 1.0)
        return length[..., None] * com

    def _mirror(self, segment: str, side: str) -> bool:
        if side not in SIDES:
            raise ComfusionError(f"side must be 'right' or 'left', got {side!r}")
        if side == "left" and segment not in self.bilateral_segments:
            raise ComfusionError(
                f"segment {segment!r} of table {self.name!r} is not a limb; use side='right'"
            )
        return side == "left"


def data_folder() -> Traversable:
    """The folder of the packaged data: the repository's top-level ``anthropometry/`` when
    comfusion runs from a source checkout (also one imported through ``PYTHONPATH`` while
    another checkout is installed in editable mode), else ``comfusion.anthropometry``."""
    checkout = files("comfusion").joinpath("..", "anthropometry")
    if checkout.joinpath("markersets").is_dir():
        return checkout
    return files("comfusion.anthropometry")


def _non_negative(value: float | np.ndarray, what: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if np.any(array < 0):  # NaN compares False: missing data passes through
        raise ComfusionError(f"{what} must not be negative")
    return array


def load_table(name: str, sex: str = "male") -> AnthropometricTable:
    """The table ``name`` ("dumas" or "deleva") for ``sex`` ("male" or "female"), cached.

    Raises ComfusionError for an unknown name or sex, or a packaged file that fails validation.
    """
    key_name = str(name).strip().lower()
    key_sex = str(sex).strip().lower()
    if key_name not in TABLE_NAMES:
        raise ComfusionError(
            f"unknown anthropometric table {name!r}; choose one of {', '.join(TABLE_NAMES)}"
        )
    if key_sex not in SEXES:
        raise ComfusionError(f"unknown sex {sex!r}; choose one of {', '.join(SEXES)}")
    return _table(key_name, key_sex)


@functools.cache
def _table(name: str, sex: str) -> AnthropometricTable:
    rows = _rows_by_sex(name)[sex]
    bilateral = frozenset(s for s in rows if _base_segment(s) in _LIMBS[name])
    return AnthropometricTable(
        name=name,
        sex=sex,
        citation=_CITATIONS[name],
        rows=MappingProxyType(rows),
        default_segments=_DEFAULT_SEGMENTS[name],
        bilateral_segments=bilateral,
    )


def _base_segment(segment: str) -> str:
    return segment.split("_alt", 1)[0]


@functools.cache
def _rows_by_sex(name: str) -> dict[str, dict[str, SegmentRow]]:
    file_name = _FILES[name]
    try:
        text = data_folder().joinpath(file_name).read_text(encoding="utf-8")
    except (FileNotFoundError, ModuleNotFoundError) as exc:
        raise ComfusionError(f"packaged table {file_name} is missing: {exc}") from None
    return _parse_table_csv(name, text, file_name)


def _parse_table_csv(name: str, text: str, source: str) -> dict[str, dict[str, SegmentRow]]:
    """Parse and validate one table file; ComfusionError naming ``source`` on any defect."""
    reader = csv.DictReader(text.splitlines())
    required = (*_TEXT_COLUMNS, *_EXTRA_TEXT_COLUMNS[name], *_NUMBER_COLUMNS[name])
    missing = [c for c in (*required, "mean_length_mm") if c not in (reader.fieldnames or ())]
    if missing:
        raise ComfusionError(f"{source}: missing columns {', '.join(missing)}")
    by_sex: dict[str, dict[str, SegmentRow]] = {sex: {} for sex in SEXES}
    for line, record in enumerate(reader, start=2):
        where = f"{source} line {line}"
        if any(record[c] is None for c in required):
            raise ComfusionError(f"{where}: too few fields")
        sex, segment = record["sex"].strip(), record["segment"].strip()
        if sex not in by_sex:
            raise ComfusionError(f"{where}: unknown sex {sex!r}")
        if segment not in _CANONICAL_ROWS[name]:
            raise ComfusionError(f"{where}: unknown segment {segment!r}")
        if segment in by_sex[sex]:
            raise ComfusionError(f"{where}: duplicate row {sex} {segment}")
        by_sex[sex][segment] = _make_row(name, record, where)
    for sex, rows in by_sex.items():
        absent = sorted(_CANONICAL_ROWS[name] - rows.keys())
        if absent:
            raise ComfusionError(f"{source}: {sex} rows missing: {', '.join(absent)}")
    return by_sex


def _make_row(name: str, record: dict[str, str], where: str) -> SegmentRow:
    pct = {c: _fraction(record[c], 100, c, where) for c in _NUMBER_COLUMNS[name]}
    length_text = (record.get("mean_length_mm") or "").strip()
    length_m = _fraction(length_text, 1000, "mean_length_mm", where) if length_text else None
    if name == "dumas":
        com = (pct["com_x_pct"], pct["com_y_pct"], pct["com_z_pct"])
        gyration = (pct["r_xx_pct"], pct["r_yy_pct"], pct["r_zz_pct"])
        products = (pct["p_xy_pct"], pct["p_xz_pct"], pct["p_yz_pct"])
        superseded = _flag(record["superseded"], "superseded", where)
    else:
        # de Leva: CoM along proximal->distal; radii (sagittal, longitudinal, transverse) = X, Y, Z
        com = (0.0, pct["com_pct"], 0.0)
        gyration = (pct["r_sag_pct"], pct["r_long_pct"], pct["r_trans_pct"])
        products = (0.0, 0.0, 0.0)
        superseded = False
    if not 0.0 < pct["mass_pct"] < 1.0:
        raise ComfusionError(f"{where}: mass_pct outside (0, 100)")
    if min(gyration) <= 0.0:
        raise ComfusionError(f"{where}: radii of gyration must be positive")
    if length_m is not None and length_m <= 0.0:
        raise ComfusionError(f"{where}: mean_length_mm must be positive")
    proximal, distal = record["proximal"].strip(), record["distal"].strip()
    if not proximal or not distal:
        raise ComfusionError(f"{where}: empty endpoint")
    return SegmentRow(
        segment=record["segment"].strip(),
        proximal=proximal,
        distal=distal,
        length_definition=record["length_definition"].strip(),
        mass_fraction=pct["mass_pct"],
        com=com,
        gyration=gyration,
        products=products,
        mean_length_m=length_m,
        alternative=_flag(record["alternative"], "alternative", where),
        superseded=superseded,
    )


def _fraction(text: str, divisor: int, column: str, where: str) -> float:
    """Decimal ``text`` / ``divisor`` computed exactly, then rounded once to the nearest float."""
    try:
        value = Decimal(text.strip())
    except InvalidOperation:
        raise ComfusionError(f"{where}: {column} is not a number: {text!r}") from None
    if not value.is_finite():
        raise ComfusionError(f"{where}: {column} is not finite: {text!r}")
    return float(value / divisor)


def _flag(text: str, column: str, where: str) -> bool:
    try:
        return _YES_NO[text.strip().lower()]
    except KeyError:
        raise ComfusionError(f"{where}: {column} must be yes or no, got {text!r}") from None


# ----------------------------------------------------------------------------------------------
# Presentation


def format_table(table: AnthropometricTable) -> str:
    """Fixed-width text rendering of every row (values in % as published), then the citation.

    Columns: segment, endpoints, mass %, CoM %, radii of gyration %, products of inertia %
    (Dumas only), mean length mm. Default rows come first; ``*`` marks alternative definitions
    and ``~`` a superseded row.
    """
    dumas = table.name == "dumas"
    # Decimals as published: Dumas 0.1 % (radii whole %), de Leva 0.01 % (radii 0.1 %).
    mass_dp, com_dp, radius_dp, length_dp = (1, 1, 0, 0) if dumas else (2, 2, 1, 1)
    headers = ["segment", "endpoints", "mass%"]
    headers += ["CoM x%", "CoM y%", "CoM z%"] if dumas else ["CoM%"]
    headers += ["r_x%", "r_y%", "r_z%"]
    headers += ["p_xy%", "p_xz%", "p_yz%"] if dumas else []
    headers += ["L mm"]

    ordered = list(table.default_segments) + [
        s for s in table.rows if s not in table.default_segments
    ]
    body: list[list[str]] = []
    for segment in ordered:
        row = table.rows[segment]
        mark = "*" if row.alternative else "~" if row.superseded else ""
        cells = [segment + mark, f"{row.proximal}-{row.distal}", _pct(row.mass_fraction, mass_dp)]
        coms = row.com if dumas else row.com[1:2]
        cells += [_pct(v, com_dp) for v in coms]
        cells += [_pct(v, radius_dp) for v in row.gyration]
        cells += [_pct(v, radius_dp) for v in row.products] if dumas else []
        length = "" if row.mean_length_m is None else f"{row.mean_length_m * 1000:.{length_dp}f}"
        cells.append(length)
        body.append(cells)

    widths = [max(len(r[i]) for r in [headers, *body]) for i in range(len(headers))]

    def render(cells: list[str]) -> str:
        pairs = enumerate(zip(cells, widths, strict=True))
        text = [c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in pairs]  # 2 text columns
        return "  ".join(text).rstrip()

    total = table.mass_fraction_total() * 100
    if dumas:
        frame = (
            "CoM from the origin (first endpoint) in the right-side SCS: X anterior, Y superior, "
            "Z right; products are signed tensor entries (published 'i' = negative)."
        )
    else:
        frame = (
            "CoM from the first endpoint along the segment; radii about the sagittal (r_x), "
            "longitudinal (r_y) and transverse (r_z) axes; no products published."
        )
    lines = [
        f"{_TITLES[table.name]} ({table.name}), {table.sex}: "
        f"default whole body = {total:.{mass_dp}f} % of body mass (limbs counted twice)",
        render(headers),
        render(["-" * w for w in widths]),
        *(render(cells) for cells in body),
        "",
        "Values in % of body mass or of segment length; * alternative definition, "
        "~ superseded (kept for reference).",
        frame,
        f"Source: {table.citation}",
    ]
    return "\n".join(lines) + "\n"


def _pct(fraction: float, decimals: int) -> str:
    value = round(fraction * 100, decimals) + 0.0  # + 0.0 turns -0.0 into 0.0
    return f"{value:.{decimals}f}"


def table_as_dict(table: AnthropometricTable) -> dict[str, Any]:
    """JSON-ready description of a table: values as fractions (see the ``units`` key).

    Keys: name, sex, citation, units, default_segments, bilateral_segments,
    mass_fraction_total, segments (one dict per row with the SegmentRow field names; tuples
    become lists, a missing mean length becomes None).
    """
    segments = []
    for row in table.rows.values():
        entry = asdict(row)
        for key in ("com", "gyration", "products"):
            entry[key] = list(entry[key])
        segments.append(entry)
    return {
        "name": table.name,
        "sex": table.sex,
        "citation": table.citation,
        "units": {
            "mass_fraction": "fraction of whole-body mass",
            "com": (
                "fraction of segment length, (x, y, z) in the right-side SCS from `proximal`"
                if table.name == "dumas"
                else "fraction of segment length, (0, f, 0): f along `proximal` -> `distal`"
            ),
            "gyration": "fraction of segment length, about the CoM, (x, y, z) axes",
            "products": "signed fraction of segment length; tensor entry = sign(p) * p**2",
            "mean_length_m": "m",
        },
        "default_segments": list(table.default_segments),
        "bilateral_segments": sorted(table.bilateral_segments),
        "mass_fraction_total": table.mass_fraction_total(),
        "segments": segments,
    }
