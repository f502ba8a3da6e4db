"""The contact correction on synthetic depth images whose geometry is known exactly: each image
is ray-cast from the default head camera onto planes and cylinders."""

import numpy as np
import pytest

from egoman_robot.egoman.camera import Pinhole
from egoman_robot.perception.contact import correct_contact
from egoman_robot.perception.depth_image import DepthImage
from egoman_robot.perception.grasps import FRONT_GRASP_TILT, TOP_GRASP_BELOW_M
from egoman_robot.retarget.calibration import load_calibration

SIZE = 480
CAMERA = Pinhole.from_fovy(90.0, SIZE, SIZE)
T_BASE_CAM = load_calibration().T_base_cam_upright  # 1 m up, 0.2 m behind the base, 40 deg down
RANGE_M = 5.0  # the synthetic sensor's range: no return beyond


def _rays() -> tuple[np.ndarray, np.ndarray]:
    """Camera centre (3,) and per-pixel base-frame ray directions (H, W, 3) scaled to z_cam = 1."""
    v, u = np.mgrid[0:SIZE, 0:SIZE].astype(float)
    cam = np.stack([(u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy, np.ones_like(u)], axis=-1)
    return T_BASE_CAM[:3, 3], cam @ T_BASE_CAM[:3, :3].T


def _plane_hits(origin, rays, point, normal, bounds=None):
    """Ray parameter t (= planar depth) where rays meet the plane, inf where they miss; bounds:
    a function of the hit points saying which lie on the bounded plate."""
    denom = rays @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((point - origin) @ normal) / denom
    t = np.where((t > 0) & (t < RANGE_M), t, np.inf)
    if bounds is not None:
        t = np.where(bounds(origin + np.where(np.isfinite(t), t, 0.0)[..., None] * rays), t, np.inf)
    return t


def _cylinder_hits(origin, rays, centre, axis, radius, half_length):
    """Ray parameter of the first hit on a finite cylinder's side (inf where none)."""
    axis = axis / np.linalg.norm(axis)
    o = origin - centre
    d_perp = rays - (rays @ axis)[..., None] * axis
    o_perp = o - (o @ axis) * axis
    a = (d_perp ** 2).sum(-1)
    b = 2 * d_perp @ o_perp
    c = o_perp @ o_perp - radius ** 2
    disc = b ** 2 - 4 * a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    hit = (disc > 0) & (t > 0)
    along = o @ axis + t * (rays @ axis)
    return np.where(hit & (np.abs(along) <= half_length), t, np.inf)


def _image(*hits) -> DepthImage:
    t = np.minimum.reduce(hits)
    return DepthImage(np.where(np.isfinite(t), t, 0.0), CAMERA, T_BASE_CAM)


def _distance_to_line(p, centre, axis):
    rel = p - centre
    return float(np.linalg.norm(rel - (rel @ axis) * axis))


@pytest.mark.parametrize("axis", [np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])], ids=["vertical", "horizontal"])
def test_a_bar_handle_moves_the_contact_onto_its_axis(axis):
    """A door 0.6 m ahead (its face towards the robot) with a 16 cm bar, 1 cm thick, 5 cm in front
    of it; the prediction 3 cm off the bar: the corrected contact lies within 1 cm of the bar's axis,
    and the grasp pinches it from the front, pitched down, fingers across the bar."""
    origin, rays = _rays()
    door = _plane_hits(origin, rays, np.array([0.6, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]),
                       lambda p: (np.abs(p[..., 1] + 0.1) < 0.2) & (p[..., 2] > 0.0) & (p[..., 2] < 0.5))
    centre, radius = np.array([0.55, -0.12, 0.3]), 0.01
    bar = _cylinder_hits(origin, rays, centre, axis, radius, 0.08)
    image = _image(door, bar)
    predicted = centre + np.array([-0.02, 0.015, -0.02]) + 0.03 * axis  # off the bar, 3 cm along it
    c = correct_contact(image, predicted, motion=np.array([-0.1, 0.0, 0.0]), closing_hint=np.array([0.0, 1.0, 0.0]))
    assert c.fitted == "bar"
    assert _distance_to_line(c.corrected, centre, axis) < 0.01
    assert (c.corrected - centre) @ axis == pytest.approx((predicted - centre) @ axis, abs=0.01)  # kept along the bar
    assert c.detail["radius_m"] == pytest.approx(radius, abs=0.003)
    approach, closing = c.approach_dir, c.closing_dir
    assert approach @ np.array([1.0, 0.0, 0.0]) == pytest.approx(np.cos(FRONT_GRASP_TILT), abs=0.02)  # into the door
    assert approach[2] == pytest.approx(-np.sin(FRONT_GRASP_TILT), abs=0.02)  # pitched down
    assert abs(closing @ axis) < 0.02 and abs(closing @ approach) < 1e-9
    assert c.shift_m == pytest.approx(np.linalg.norm(c.corrected - predicted))
    assert c.to_dict()["fitted"] == "bar" and len(c.to_dict()["pixel"]) == 2


def test_an_upright_object_is_taken_from_above_under_its_top():
    """A bottle-like cylinder (2.8 cm radius, 20 cm tall) on the table: the contact goes onto
    its axis, TOP_GRASP_BELOW_M under its top; the approach points down."""
    origin, rays = _rays()
    table = _plane_hits(origin, rays, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    base = np.array([0.6, -0.15, 0.0])
    body = _cylinder_hits(origin, rays, base + [0, 0, 0.1], np.array([0.0, 0.0, 1.0]), 0.028, 0.1)
    cap = _plane_hits(origin, rays, base + [0, 0, 0.2], np.array([0.0, 0.0, 1.0]),
                      lambda p: np.linalg.norm(p[..., :2] - base[:2], axis=-1) < 0.028)
    image = _image(table, body, cap)
    predicted = base + np.array([0.02, 0.015, 0.17])
    c = correct_contact(image, predicted, motion=np.array([0.0, 0.0, 0.15]), closing_hint=np.array([0.3, 1.0, 0.0]))
    assert c.fitted == "upright"
    assert np.linalg.norm(c.corrected[:2] - base[:2]) < 0.005
    assert c.corrected[2] == pytest.approx(0.2 - TOP_GRASP_BELOW_M, abs=0.003)
    np.testing.assert_allclose(c.approach_dir, [0, 0, -1])
    assert c.closing_dir[2] == 0 and c.closing_dir @ np.array([0.3, 1.0, 0.0]) > 0.9


def test_a_plate_pushed_towards_the_camera_is_pushed_from_behind_below_its_edge():
    """A plate standing up (a laptop lid) whose top edge lies inside the local cloud: the
    prediction moving towards the camera puts the contact behind the plate, below the edge."""
    origin, rays = _rays()
    table = _plane_hits(origin, rays, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    lid = _plane_hits(origin, rays, np.array([0.5, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]),
                      lambda p: (np.abs(p[..., 1]) < 0.15) & (p[..., 2] < 0.22))
    image = _image(table, lid)
    predicted = np.array([0.51, 0.02, 0.2])  # 1 cm behind, 2 cm under the edge
    c = correct_contact(image, predicted, motion=np.array([-0.1, 0.0, -0.1]), closing_hint=np.array([0.0, 1.0, 0.0]))
    assert c.fitted == "edge" and c.detail["side"] == "behind"
    assert c.corrected[0] > 0.5  # behind the plate's seen face
    assert c.corrected[2] <= 0.22 - 0.029  # at least the inset under the edge
    assert c.approach_dir is None  # a push keeps the predicted orientation


def test_nothing_near_the_contact_leaves_it_where_it_was():
    image = _image(np.full((SIZE, SIZE), np.inf))
    c = correct_contact(image, np.array([0.6, 0.0, 0.3]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    assert c.fitted == "none" and c.shift_m == 0.0 and c.detail["why"] == "too few points with a return"
    behind = correct_contact(image, np.array([-1.0, 0.0, 0.3]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    assert behind.fitted == "none" and behind.pixel is None


def test_a_door_handle_turns_about_the_panels_far_edge_and_a_drawer_handle_slides_out():
    """A door 0.6 m ahead spanning y -0.16..0.2 with its upright bar 4 cm in from the right edge:
    the hinge is the left edge, 2 cm (the door's assumed thickness) behind the face, and a
    positive turn about it brings the handle towards the camera. A level bar: a slide outwards."""
    from egoman_robot.perception.articulation import ArticulationConfig, guess_articulation

    origin, rays = _rays()
    up = np.array([0.0, 0.0, 1.0])
    door = _plane_hits(origin, rays, np.array([0.6, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]),
                       lambda p: (p[..., 1] > -0.16) & (p[..., 1] < 0.2) & (p[..., 2] > 0.0) & (p[..., 2] < 0.5))
    centre = np.array([0.55, -0.12, 0.3])
    image = _image(door, _cylinder_hits(origin, rays, centre, up, 0.01, 0.08))
    c = correct_contact(image, centre + [-0.01, 0.01, 0.0], np.array([-0.1, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    guess = guess_articulation(image, c)
    assert guess is not None and guess.kind == "arc"
    thickness = ArticulationConfig().door_thickness_m
    np.testing.assert_allclose(guess.point[:2], [0.6 + thickness, 0.2], atol=0.01)
    opening = np.cross(guess.axis, c.corrected - guess.point)  # the handle's motion under a positive turn
    assert opening @ np.array([-1.0, 0.0, 0.0]) > 0  # towards the camera
    level = _image(door, _cylinder_hits(origin, rays, centre, np.array([0.0, 1.0, 0.0]), 0.01, 0.08))
    c = correct_contact(level, centre + [-0.01, 0.0, 0.01], np.array([-0.1, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    slide = guess_articulation(level, c)
    assert slide is not None and slide.kind == "line"
    np.testing.assert_allclose(slide.axis, [-1.0, 0.0, 0.0], atol=0.01)


def test_a_wide_door_seen_at_a_slant_and_from_above_is_found_to_its_far_edge():
    """A 32 cm door turned 50 deg towards the side, below the camera: its line at the bar's height
    crosses many image rows, and its hinge (the far edge) is still found, within 1.5 cm."""
    from egoman_robot.perception.articulation import ArticulationConfig, guess_articulation

    origin, rays = _rays()
    up = np.array([0.0, 0.0, 1.0])
    a = np.radians(50.0)
    towards = np.array([-np.cos(a), -np.sin(a), 0.0])  # the door's face looks back towards the robot, to the side
    side = np.cross(up, towards)
    bar = np.array([0.55, 0.3, 0.25])
    face = bar - 0.05 * towards  # the bar stands 5 cm proud of the face

    def on_door(p):
        s = (p - face) @ side
        return (s > -0.28) & (s < 0.04) & (p[..., 2] > 0.0) & (p[..., 2] < 0.5)

    door = _plane_hits(origin, rays, face, towards, on_door)
    image = _image(door, _cylinder_hits(origin, rays, bar, up, 0.01, 0.08))
    c = correct_contact(image, bar + 0.02 * towards + [0.0, 0.0, 0.01], -0.1 * towards, side)
    guess = guess_articulation(image, c)
    assert guess is not None and guess.kind == "arc", c
    hinge = face - 0.28 * side - ArticulationConfig().door_thickness_m * towards
    assert np.linalg.norm(guess.point[:2] - hinge[:2]) < 0.015, (guess.to_dict(), hinge)
