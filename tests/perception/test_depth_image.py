"""Depth images: pixels <-> base-frame points, and the checks on what a depth file may hold."""

import numpy as np
import pytest

from egoman_robot.egoman.camera import Pinhole
from egoman_robot.errors import EgomanError
from egoman_robot.perception.depth_image import DepthImage, read_depth, read_pinhole
from egoman_robot.retarget.calibration import load_calibration

CAMERA = Pinhole(200.0, 210.0, 79.5, 59.5, 160, 120)
T = load_calibration().T_base_cam_upright


def test_a_pixel_and_its_point_map_onto_each_other():
    depth = np.full((120, 160), 1.25)
    image = DepthImage(depth, CAMERA, T)
    rows, cols = np.array([0, 30, 119]), np.array([0, 100, 159])
    points, valid = image.points(rows, cols)
    assert valid.all()
    np.testing.assert_allclose(image.to_camera(points)[:, 2], 1.25)
    for (r, c), p in zip(zip(rows, cols), points):
        uv, inside = image.project(p)
        assert inside
        np.testing.assert_allclose(uv, [c, r], atol=1e-9)
    np.testing.assert_allclose(image.camera_position, T[:3, 3])


@pytest.mark.parametrize("depth, message", [
    (np.ones((120, 161)), "161 x 120 pixels but its intrinsics are for 160 x 120"),
    (np.where(np.eye(120, 160) > 0, np.nan, 1.0), "120 values that are not finite"),
    (-np.ones((120, 160)), "must lie in 0..100 m"),
    (np.ones(160), "must be a 2-D"),
])
def test_bad_depth_images_are_refused_naming_the_problem(depth, message):
    with pytest.raises(EgomanError, match=message):
        DepthImage(depth, CAMERA, T)


def test_depth_files_are_read_with_the_bounded_reader(tmp_path):
    good = tmp_path / "d.npy"
    np.save(good, np.full((4, 5), 0.8, dtype=np.float32))
    assert read_depth(good).shape == (4, 5)
    objects = tmp_path / "o.npy"
    np.save(objects, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    for path, message in ((objects, "not a plain numpy array"), (tmp_path / "missing.npy", "cannot read"),
                          (tmp_path / "d.npy.txt", "cannot read")):
        with pytest.raises(EgomanError, match=message):
            read_depth(path)
    ints = tmp_path / "i.npy"
    np.save(ints, np.ones((4, 5), dtype=np.uint16))
    with pytest.raises(EgomanError, match="not a plain numpy array of kind f"):
        read_depth(ints)
    flat = tmp_path / "f.npy"
    np.save(flat, np.ones(5))
    with pytest.raises(EgomanError, match="2-D"):
        read_depth(flat)


def test_pinhole_intrinsics_files(tmp_path):
    path = tmp_path / "k.json"
    path.write_text('{"fx": 300, "fy": 300, "cx": 159.5, "cy": 119.5, "width": 320, "height": 240}')
    assert read_pinhole(path) == Pinhole(300.0, 300.0, 159.5, 119.5, 320, 240)
    cases = (('{"fx": 300}', "lacks cx"),
             ('{"fx": -1, "fy": 300, "cx": 1, "cy": 1, "width": 2, "height": 2}', "fx must be a positive number"),
             ('{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 2.5, "height": 2}', "width must be a positive integer"))
    for text, message in cases:
        path.write_text(text)
        with pytest.raises(EgomanError, match=message):
            read_pinhole(path)
