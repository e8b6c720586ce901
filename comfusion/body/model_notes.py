"""The notes of a kinematic CoM on what it is built from (:func:`setup_notes`): the marker set,
the table, the plan's fallbacks, how the subject measurements were read, the joint-centre rules
and the approximations of the plan's model with the table. Text only: no DataWarning is issued
here (:mod:`.model` issues them)."""

from __future__ import annotations

from comfusion.body.joints import HEAD_VERTEX_RATIO
from comfusion.body.markersets import MarkerSet, Plan
from comfusion.body.measurements import MeasurementUnit
from comfusion.body.segments import TOE_FOOT_FRACTION, hat_parameters
from comfusion.body.tables import AnthropometricTable

__all__ = ["setup_notes"]


def setup_notes(
    ms: MarkerSet,
    tab: AnthropometricTable,
    plan: Plan,
    sex: str,
    decisions: list[MeasurementUnit],
    rule_notes: list[str],
) -> list[str]:
    """The notes on what the model is built from: the marker set, the table, the plan's
    fallbacks, the measurement units, the joint centres' rules, the model's approximations."""
    notes = [f"marker set {ms.name}: {ms.description}", f"table: {tab.citation}"]
    notes += [line for line in plan.fallbacks if not line.startswith(("HAT", "model"))]
    notes += _unit_notes(decisions)
    notes += rule_notes
    notes += _model_notes(tab, plan, sex)
    return notes


def _unit_notes(decisions: list[MeasurementUnit]) -> list[str]:
    """One note when a subject measurement is not in Vicon's mm or is not used; none for the
    unremarkable case (every length in mm, plausible); ``inspect`` lists every decision."""
    unusual = [d for d in decisions if d.unit != "mm"]
    if not unusual:
        return []
    shown = "; ".join(
        f"{d.name} {d.written:g} read as {d.unit}" if d.unit else f"{d.name} {d.written:g} not used"
        for d in unusual[:6]
    )
    more = f" and {len(unusual) - 6} more" if len(unusual) > 6 else ""
    return [f"subject measurements, units decided against the markers: {shown}{more}"]


def _model_notes(tab: AnthropometricTable, plan: Plan, sex: str) -> list[str]:
    """The rules and approximations of the plan's model with this table."""
    notes = []
    if tab.name == "dumas" or plan.model != "full":
        notes.append(
            "lumbar joint centre: Dumas & Wojtusch 2018 regression on the pelvic width "
            f"({sex}); knee {_sided(plan, 'knee')}, ankle {_sided(plan, 'ankle')} rule"
        )
    if plan.model == "full":
        notes.append(
            f"cervical joint centre: Dumas et al. 2007 regression from C7 and CLAV ({sex}); "
            "shoulder, elbow, wrist and hand centres: Plug-in Gait rules" + _arm_rules(plan)
        )
        if tab.name == "dumas":
            notes.append(
                "Dumas endpoints from Plug-in Gait markers: head vertex = head-marker centroid "
                f"+ {HEAD_VERTEX_RATIO} x front-back head-marker distance up the head axis; "
                "SUP = CLAV on the skin; MIDMH25 = Plug-in Gait hand centre; MIDMH15 = TOE; "
                "foot X axis along HEE->TOE"
            )
        else:
            notes.append(
                "de Leva endpoints from Plug-in Gait markers: head & neck by the alternative "
                "VERT-CERV row (no marker near the gonion); VERT = head-marker centroid + "
                f"{HEAD_VERTEX_RATIO} x front-back head-marker distance; SUPR = CLAV and CERV = "
                "C7 on the skin; MET3 = Plug-in Gait hand centre; LMAL = ANK on the skin; "
                f"HEEL = HEE on the skin; TTIP extrapolated with TOE at {TOE_FOOT_FRACTION} of "
                "the foot length"
            )
    else:
        params = hat_parameters(tab)
        placement = {
            "shoulders": "axis and size from the origin to the mid-shoulder markers",
            "thorax": "axis and size from the origin to the midpoint of C7 and CLAV",
            "pelvis": "kept upright along the lab vertical, sized by thigh + shank length",
        }[plan.hat]
        reduced = (
            "; the trial has no head or arm markers for the set's full model"
            if plan.markerset.model == "full"
            else ""
        )
        notes.append(
            f"HAT: head, arms and trunk as ONE rigid segment ({100 * params.mass_fraction:.1f} % "
            f"of body mass) in a neutral posture, origin {params.origin}, {placement}; arm swing "
            "and trunk/head motion relative to it are ignored, which adds about 1-3 cm of "
            "whole-body CoM error in walking (more with large arm or trunk motion, or trunk "
            f"proportions unlike the table's adults){reduced}"
        )
    return notes


def _sided(plan: Plan, joint: str) -> str:
    """``chord`` or ``midpoint (left), chord (right)`` when the sides differ."""
    left, right = plan.rule(joint, "L"), plan.rule(joint, "R")
    return left if left == right else f"{left} (left), {right} (right)"


def _arm_rules(plan: Plan) -> str:
    """The non-Plug-in Gait arm rules used, as a clause (empty for Plug-in Gait throughout)."""
    default = {"elbow": "chord", "wrist": "bar", "hand": "chord"}
    other = [
        f"{joint} {_sided(plan, joint)}"
        for joint in default
        if {plan.rule(joint, "L"), plan.rule(joint, "R")} != {default[joint]}
    ]
    return f" except {', '.join(other)}" if other else ""
