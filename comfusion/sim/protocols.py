"""Marker protocols of the simulator: which labels a lab's protocol writes and where each marker
sits on the true body, by its anatomical definition.

Owns :data:`PROTOCOLS` (the names ``SimulationConfig.protocol`` accepts), :func:`protocol_markers`
(the labels and the site of each) and :func:`protocol_sites` (the anatomical sites the Plug-in
Gait body of :mod:`.truebody` does not already have: medial epicondyles and malleoli, the 1st and
5th metatarsal heads, the greater trochanter, the fibula head, the tibial tuberosity, the medial
humeral epicondyle, the 2nd and 5th metacarpal heads, a single dorsal wrist marker, T8, the top,
front and rear of the head, thigh and shank clusters). The labels are defined here from each
protocol's documentation, independently of the marker-set TOML files that read them, so that
simulating a protocol and reading it back tests those files.

``plugin-gait`` (the default) is the 36 Plug-in Gait markers of :data:`.truebody.MARKERS`,
unchanged. The others:

* ``cgm2``: Plug-in Gait plus the medial knee (KNM) and medial malleolus (MED) markers.
* ``davis``: the Davis protocol as BTS writes it (``sacrum``, ``r asis``, ``r thigh`` = greater
  trochanter, ``r bar 1`` = thigh wand, ``r knee 1`` = lateral epicondyle, ``r knee 2`` = fibula
  head, ``r bar 2`` = shank wand, ``r mall``, ``r met`` = 5th metatarsal head, ``r heel``,
  ``c7``, ``r should`` = acromion).
* ``ior``: ISB / IOR anatomical labels, full body (L_IAS, L_IPS, SNJ, SXS, CV7, TV8, L_FTC,
  L_WAND1, L_FLE, L_FME, L_FAX, L_TTC, L_WAND2, L_FAL, L_TAM, L_FCC, L_FM1, L_FM5, L_SAJ, L_HLE,
  L_HME, L_RSP, L_UHE, L_HM2, L_HM5, head L_HDF/L_HDB).
* ``helen-hayes``: Motion Analysis Cortex labels (VSAC, THI, KNE twice: lateral then medial,
  SHA, ANK twice, HEE, R.TO; THEA/FHEA/RHEA, SHO, ELB, WRI, ROFF).
* ``codamotion``: L.ASIS, L.PSIS, L.Thigh.Wand, L.Knee, L.Shank.Wand, L.Ankle, L.Heel, L.Toe,
  L.Shoulder.
* ``clusters``: LASIS/LPSIS, thigh and shank clusters RT1..4 / RS1..4, RKL/RKM, RAL/RAM, RFL/RFM
  (5th / 1st metatarsal heads), RH.
* ``anatomical``: anatomical-landmark codes LASI, LPSI, LGRT, LLFC/LMFC, LTTB, LLMA/LMMA, LCAL,
  LMT1/LMT5, thigh/shank clusters LTH1..3 / LTB1..3, C7, CLAV, LSHO.

Units: m, in each segment's SCS (Dumas 2007: X anterior, Y proximal, Z right). Imports:
``config`` and ``truebody`` of the simulator.
"""

from __future__ import annotations

import numpy as np

from .config import PROTOCOL_NAMES, SimulationConfig
from .truebody import MARKERS, TrueBody, side_sign

__all__ = ["PROTOCOLS", "protocol_markers", "protocol_sites"]

PROTOCOLS = PROTOCOL_NAMES

_X, _Y, _Z = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])


def _sided(pairs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """(label with ``{s}``/``{S}``/``{side}``, site with ``{S}``) for both sides, left first."""
    out = []
    for s, word in (("l", "left"), ("r", "right")):
        for label, site in pairs:
            out.append((label.format(s=s, S=s.upper(), side=word), site.format(s=s, S=s.upper())))
    return out


# (label, site) per protocol other than Plug-in Gait and CGM2 (which extend MARKERS), in the
# file's order; see the module docstring for each protocol's source.
_PROTOCOL_TABLES: dict[str, list[tuple[str, str]]] = {
    "davis": [("sacrum", "SACR"), ("c7", "C7")]
    + _sided(
        [
            ("{s} asis", "{S}ASI"),
            ("{s} thigh", "{S}GTR"),
            ("{s} bar 1", "{S}THI"),
            ("{s} knee 1", "{S}KNE"),
            ("{s} knee 2", "{S}FIB"),
            ("{s} bar 2", "{S}TIB"),
            ("{s} mall", "{S}ANK"),
            ("{s} met", "{S}MT5"),
            ("{s} heel", "{S}HEE"),
            ("{s} should", "{S}SHO"),
        ]
    ),
    "ior": [("SNJ", "CLAV"), ("SXS", "STRN"), ("CV7", "C7"), ("TV8", "T8"), ("R_SCAP", "RBAK")]
    + _sided(
        [
            ("{S}_IAS", "{S}ASI"),
            ("{S}_IPS", "{S}PSI"),
            ("{S}_HDF", "{S}FHD"),
            ("{S}_HDB", "{S}BHD"),
            ("{S}_SAJ", "{S}SHO"),
            ("{S}_HLE", "{S}ELB"),
            ("{S}_HME", "{S}ELM"),
            ("{S}_RSP", "{S}WRA"),
            ("{S}_UHE", "{S}WRB"),
            ("{S}_HM2", "{S}MH2"),
            ("{S}_HM5", "{S}MH5"),
            ("{S}_FTC", "{S}GTR"),
            ("{S}_WAND1", "{S}THI"),
            ("{S}_FLE", "{S}KNE"),
            ("{S}_FME", "{S}KNM"),
            ("{S}_FAX", "{S}FIB"),
            ("{S}_TTC", "{S}TTB"),
            ("{S}_WAND2", "{S}TIB"),
            ("{S}_FAL", "{S}ANK"),
            ("{S}_TAM", "{S}ANM"),
            ("{S}_FCC", "{S}HEE"),
            ("{S}_FM1", "{S}MT1"),
            ("{S}_FM5", "{S}MT5"),
        ]
    ),
    "helen-hayes": [("THEA", "HEAD_TOP"), ("FHEA", "HEAD_FRONT"), ("RHEA", "HEAD_REAR")]
    + [("ROFF", "RBAK"), ("VSAC", "SACR")]
    + _sided(
        [
            ("{S}SHO", "{S}SHO"),
            ("{S}ELB", "{S}ELB"),
            ("{S}WRI", "{S}WRI"),
            ("{S}ASI", "{S}ASI"),
            ("{S}THI", "{S}THI"),
            ("{S}KNE", "{S}KNE"),
            ("{S}KNE", "{S}KNM"),
            ("{S}SHA", "{S}TIB"),
            ("{S}ANK", "{S}ANK"),
            ("{S}ANK", "{S}ANM"),
            ("{S}HEE", "{S}HEE"),
            ("{S}.TO", "{S}TOE"),
        ]
    ),
    "codamotion": _sided(
        [
            ("{S}.ASIS", "{S}ASI"),
            ("{S}.PSIS", "{S}PSI"),
            ("{S}.Thigh.Wand", "{S}THI"),
            ("{S}.Knee", "{S}KNE"),
            ("{S}.Shank.Wand", "{S}TIB"),
            ("{S}.Ankle", "{S}ANK"),
            ("{S}.Heel", "{S}HEE"),
            ("{S}.Toe", "{S}TOE"),
            ("{S}.Shoulder", "{S}SHO"),
        ]
    ),
    "clusters": _sided(
        [("{S}ASIS", "{S}ASI"), ("{S}PSIS", "{S}PSI")]
        + [(f"{{S}}T{k}", f"{{S}}THIGH{k}") for k in range(1, 5)]
        + [("{S}KL", "{S}KNE"), ("{S}KM", "{S}KNM")]
        + [(f"{{S}}S{k}", f"{{S}}SHANK{k}") for k in range(1, 5)]
        + [("{S}AL", "{S}ANK"), ("{S}AM", "{S}ANM"), ("{S}FL", "{S}MT5")]
        + [("{S}FM", "{S}MT1"), ("{S}H", "{S}HEE")]
    ),
    "anatomical": [("C7", "C7"), ("CLAV", "CLAV")]
    + _sided(
        [("{S}SHO", "{S}SHO"), ("{S}ASI", "{S}ASI"), ("{S}PSI", "{S}PSI")]
        + [("{S}GRT", "{S}GTR")]
        + [(f"{{S}}TH{k}", f"{{S}}THIGH{k}") for k in range(1, 4)]
        + [("{S}LFC", "{S}KNE"), ("{S}MFC", "{S}KNM"), ("{S}TTB", "{S}TTB")]
        + [(f"{{S}}TB{k}", f"{{S}}SHANK{k}") for k in range(1, 4)]
        + [("{S}LMA", "{S}ANK"), ("{S}MMA", "{S}ANM"), ("{S}CAL", "{S}HEE")]
        + [("{S}MT1", "{S}MT1"), ("{S}MT5", "{S}MT5")]
    ),
}


def protocol_markers(protocol: str) -> tuple[tuple[str, str], ...]:
    """(label, site) of every marker ``protocol`` writes, in the file's order; sites are keys of
    ``TrueBody.sites`` or of :func:`protocol_sites`."""
    if protocol == "plugin-gait":
        return tuple((label, label) for label in MARKERS)
    if protocol == "cgm2":
        extra = _sided([("{S}KNM", "{S}KNM"), ("{S}MED", "{S}ANM")])
        return tuple((label, label) for label in MARKERS) + tuple(extra)
    return tuple(_PROTOCOL_TABLES[protocol])


def protocol_sites(
    cfg: SimulationConfig, body: TrueBody, rng: np.random.Generator
) -> dict[str, tuple[str, np.ndarray]]:
    """The anatomical sites the protocols need beyond ``body.sites``: (segment, SCS position m),
    each with its own placement error (``cfg.landmark_sd_m``) drawn from ``rng``."""
    h, r = body.height_m, cfg.marker_diameter_m / 2
    m = body.measurements
    sites: dict[str, tuple[str, np.ndarray]] = {}
    for side in "lr":
        s, zs = side.upper(), side_sign(side)
        thigh, leg, foot = (f"{seg}_{side}" for seg in ("thigh", "leg", "foot"))
        arm, forearm, hand = (f"{seg}_{side}" for seg in ("arm", "forearm", "hand"))
        kjc, ajc = body.sites[f"KJC_{side}"][1], body.sites[f"AJC_{side}"][1]
        ejc, wjc = body.sites[f"EJC_{side}"][1], body.sites[f"WJC_{side}"][1]
        # Medial epicondyles and malleoli: the lateral markers mirrored across the joint centre
        # along the joint axis (the true widths; the written measurements carry caliper error).
        for name, lateral, centre, segment in (
            ("KNM", "KNE", kjc, thigh),
            ("ANM", "ANK", ajc, leg),
            ("ELM", "ELB", ejc, arm),
        ):
            offset = (body.sites[s + lateral][1] - centre) @ _Z
            sites[s + name] = (segment, centre - offset * _Z)
        # Greater trochanter (lateral, just below the hip centre), fibula head (posterolateral
        # below the knee), tibial tuberosity (anterior below the knee).
        sites[f"{s}GTR"] = (thigh, np.array([0.0, -0.03 * h, zs * 0.05 * h]))
        sites[f"{s}FIB"] = (leg, np.array([-0.012 * h, -0.035 * h, zs * 0.030 * h]))
        sites[f"{s}TTB"] = (leg, np.array([0.030 * h, -0.045 * h, 0.0]))
        # 1st and 5th metatarsal heads: their midpoint is the Dumas MIDMH15, markers on the skin.
        mid15 = body.sites[f"MIDMH15_{side}"][1]
        half = body.foot["half_width"] * 0.8
        sites[f"{s}MT1"] = (foot, mid15 + np.array([0.01 * h, 0.0, -zs * (half + r)]))
        sites[f"{s}MT5"] = (foot, mid15 + np.array([-0.01 * h, 0.0, zs * (half + r)]))
        # 2nd and 5th metacarpal heads (MIDMH25 between them), one dorsal wrist marker.
        mid25 = body.sites[f"MIDMH25_{side}"][1]
        sites[f"{s}MH2"] = (hand, mid25 + zs * (0.018 * h + r) * _Z)
        sites[f"{s}MH5"] = (hand, mid25 - zs * (0.018 * h + r) * _Z)
        sites[f"{s}WRI"] = (forearm, wjc - (m[f"{s}WristWidth"] / 2 + r) * _X)
        # Clusters of four on a lateral plate at mid-segment (orientation only).
        for segment, length, name in ((thigh, kjc, "THIGH"), (leg, ajc, "SHANK")):
            centre = 0.5 * length + zs * (0.055 * h) * _Z + 0.02 * h * _X
            corners = ((1, 1), (-1, 1), (-1, -1), (1, -1))
            for k, (a, b) in enumerate(corners, start=1):
                offset = 0.025 * h * (a * _X + b * _Y)
                sites[f"{s}{name}{k}"] = (segment, centre + offset)
    c7, t10 = body.sites["C7"][1], body.sites["T10"][1]
    sites["T8"] = ("torso", c7 + 0.8 * (t10 - c7))
    head = {k: body.sites[k][1] for k in ("LFHD", "RFHD", "LBHD", "RBHD", "HV")}
    sites["HEAD_TOP"] = ("head_neck", head["HV"] + r * _Y)
    sites["HEAD_FRONT"] = ("head_neck", 0.5 * (head["LFHD"] + head["RFHD"]) + r * _X)
    sites["HEAD_REAR"] = ("head_neck", 0.5 * (head["LBHD"] + head["RBHD"]) - r * _X)
    return {
        name: (segment, position + cfg.landmark_sd_m * rng.standard_normal(3))
        for name, (segment, position) in sites.items()
    }
