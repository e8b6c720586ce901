"""Central axis, projection, contact and wrench-completeness masks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from comfusion.plates import (
    central_axis_point,
    central_axis_projection,
    contact_mask,
    feet_off_plates,
    feet_still_off_plates,
    force_deficit,
    point_in_plate,
)

UP = np.array([0.0, 0.0, 1.0])
vectors = arrays(np.float64, 3, elements=st.floats(-2.0, 2.0, allow_nan=False))


def test_central_axis_of_a_point_load_passes_through_it():
    """A force f applied at p with no free moment: tau = p x f; the axis is the line of action."""
    p = np.array([0.3, -0.2, 0.0])
    f = np.array([40.0, 10.0, 700.0])
    tau = np.cross(p, f)[None]
    point = central_axis_point(f[None], tau)[0]
    # the axis point is p moved along f to the foot of the perpendicular from the origin
    assert np.allclose(np.cross(point - p, f), 0, atol=1e-12)
    assert abs(point @ f) < 1e-9


def test_projection_of_a_point_on_the_axis_is_itself():
    c = np.array([0.25, -0.15, 0.95])
    f = np.array([20.0, -30.0, 690.0])
    tau = np.cross(c, f)[None]  # the CoM on the central axis: no angular momentum change
    assert np.allclose(central_axis_projection(c[None], f[None], tau), c, atol=1e-12)


def test_projection_moves_only_perpendicular_to_the_force():
    c = np.array([[0.25, -0.15, 0.95]])
    f = np.array([[0.0, 0.0, 700.0]])
    axis_through = np.array([0.20, -0.10, 0.0])
    tau = np.cross(axis_through, f[0])[None] + np.array([[0, 0, 3.0]])  # a free moment
    cp = central_axis_projection(c, f, tau)
    np.testing.assert_allclose(cp[0], [0.20, -0.10, 0.95], atol=1e-12)


@given(vectors, vectors, vectors)
@settings(max_examples=200)
def test_projection_laws(c, p, f_dir):
    f = f_dir + np.array([0, 0, 5.0])  # away from zero
    tau = np.cross(p, f) + 0.3 * f  # a wrench with a pitch (moment along f)
    cp = central_axis_projection(c[None], f[None], tau[None])[0]
    # cp lies on the axis: the moment about cp is parallel to f
    moment_at_cp = tau - np.cross(cp, f)
    assert np.linalg.norm(np.cross(moment_at_cp, f)) <= 1e-9 * (
        1 + np.linalg.norm(tau)
    ) * np.linalg.norm(f)
    # c - cp is perpendicular to f (orthogonal projection), and projecting twice changes nothing
    assert abs((c - cp) @ f) <= 1e-9 * (1 + np.linalg.norm(c)) * np.linalg.norm(f)
    again = central_axis_projection(cp[None], f[None], tau[None])[0]
    np.testing.assert_allclose(again, cp, atol=1e-9)


def test_no_force_gives_nan_and_no_contact():
    f = np.zeros((1, 3))
    assert np.isnan(central_axis_projection(np.ones((1, 3)), f, f)).all()
    force = np.array([[0, 0, 99.0], [0, 0, 100.0], [np.nan, 0, 0]])
    assert contact_mask(force).tolist() == [False, True, False]


def test_point_in_plate_with_margin_and_any_corner_order():
    corners = np.array([[0.5, 0, 0], [0, 0, 0], [0, 0.6, 0], [0.5, 0.6, 0]])
    points = np.array([[0.25, 0.3, 0.1], [0.52, 0.3, 0], [0.56, 0.3, 0], [-0.02, -0.02, 0]])
    assert point_in_plate(points, corners, UP, 0.03).tolist() == [True, True, False, True]
    assert point_in_plate(points, corners[::-1], UP, 0.0).tolist() == [True, False, False, False]


def _foot(x, z):
    """(n, 2, 3) heel/toe markers at horizontal position x and lowest height z."""
    heel = np.column_stack([x, np.zeros_like(x), z])
    toe = heel + [0.15, 0, 0.01]
    return np.stack([heel, toe], axis=1)


def test_a_planted_foot_off_the_plates_makes_the_wrench_incomplete():
    n = 100
    plate = np.array([[0.5, -0.3, 0], [0, -0.3, 0], [0, 0.3, 0], [0.5, 0.3, 0]])
    on_plate = _foot(np.full(n, 0.2), np.full(n, 0.03))
    t = np.arange(n) / 100
    swinging = _foot(np.full(n, 1.5), 0.03 + 0.15 * np.sin(np.pi * t))  # in the air mid-trial
    off = feet_off_plates([on_plate, swinging], [plate], UP, 100.0)
    assert off[:2].all() and not off[30:70].any()  # on the floor beside the plate, then not
    planted = _foot(np.full(n, 1.5), np.full(n, 0.03))
    assert feet_off_plates([on_plate, planted], [plate], UP, 100.0).all()
    missing = np.full((n, 2, 3), np.nan)
    assert feet_off_plates([on_plate, missing], [plate], UP, 100.0).all()


def test_force_deficit():
    weight = 700.0
    measured = np.array([700.0, 500.0, 300.0])
    expected = np.array([700.0, 700.0, 700.0])
    assert force_deficit(measured, expected, weight).tolist() == [False, True, True]


def test_a_still_foot_off_the_plates_at_any_height_is_seen_to_the_trial_ends():
    n = 100
    plate = np.array([[0.5, -0.3, 0], [0, -0.3, 0], [0, 0.3, 0], [0.5, 0.3, 0]])
    on_box = _foot(np.full(n, 1.5), np.full(n, 0.23))  # still, 20 cm up, beside the plate
    assert feet_still_off_plates([on_box], [plate], UP, 100.0).all()
    on_plate = _foot(np.full(n, 0.2), np.full(n, 0.23))  # still over the plate: it measures it
    assert not feet_still_off_plates([on_plate], [plate], UP, 100.0).any()
    t = np.arange(n) / 100
    stepping = _foot(1.5 + 1.2 * t, 0.03 + 0.1 * np.sin(np.pi * t))  # a swing at 1.2 m/s
    assert not feet_still_off_plates([stepping], [plate], UP, 100.0).any()
    apex = _foot(np.full(n, 1.5), 0.5 - 4.9 * (t - 0.5) ** 2)  # ballistic: still for 0.04 s
    assert not feet_still_off_plates([apex], [plate], UP, 100.0).any()
