import json
import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from egoman_robot.egoman.camera import Fisheye624, read_intrinsics
from egoman_robot.errors import EgomanError

# The laptop example's calibration (egoman-format.md §1.2), typed in so these tests need no files.
LAPTOP_PARAMS = [
    609.007692775283, 711.645325182511, 709.5544214125305,
    0.3957448999353377, -0.3688660543388358, -0.2004708250214199,
    1.661756180366758, -2.048435376819981, 0.7366721324044013,
    0.0006839423331725383, 0.0004129735305995974,
    -0.001533925053772821, 2.353719271024794e-05, -0.0008969542736250293, -5.813123601308157e-05,
]  # fmt: skip


def reference_project(point, params, size=(1408, 1408)):
    """Scalar transcription of the formula in egoman-format.md §1.2."""
    x, y, z = point
    if z <= 0:
        return None
    f, cu, cv, k0, k1, k2, k3, k4, k5, p0, p1, s0, s1, s2, s3 = params
    a, b = x / z, y / z
    r = math.hypot(a, b)
    th = math.atan(r)
    thd = th + k0 * th**3 + k1 * th**5 + k2 * th**7 + k3 * th**9 + k4 * th**11 + k5 * th**13
    xr, yr = (thd * a / r, thd * b / r) if r > 1e-9 else (thd, 0.0)
    rd2 = xr**2 + yr**2
    tu = p0 * (2 * xr**2 + rd2) + 2 * p1 * xr * yr
    tv = p1 * (2 * yr**2 + rd2) + 2 * p0 * xr * yr
    u = f * (xr + tu + s0 * rd2 + s1 * rd2**2) + cu
    v = f * (yr + tv + s2 * rd2 + s3 * rd2**2) + cv
    return (u, v) if 0 <= u < size[0] and 0 <= v < size[1] else None


@pytest.fixture
def cam():
    return Fisheye624(np.array(LAPTOP_PARAMS), 1408, 1408)


def test_optical_axis_hits_principal_point(cam):
    uv, valid = cam.project_raw([0.0, 0.0, 2.0])
    assert valid
    np.testing.assert_allclose(uv, [cam.cu, cam.cv], atol=1e-9)
    uv_up, valid_up = cam.project_upright([0.0, 0.0, 2.0])
    assert valid_up
    np.testing.assert_allclose(uv_up, [1408 - 1 - cam.cv, cam.cu], atol=1e-9)


def test_matches_scalar_formula_with_distortion(cam):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.8, -0.8, 0.2], [0.8, 0.8, 1.0], (200, 3))
    uv, valid = cam.project_raw(pts)
    for p, q, ok in zip(pts, uv, valid):
        ref = reference_project(p, LAPTOP_PARAMS)
        assert ok == (ref is not None)
        if ref is not None:
            np.testing.assert_allclose(q, ref, rtol=0, atol=1e-9)
    assert 20 < valid.sum() < 200  # the sample covers both inside and outside the image


def test_upright_is_raw_rotated_clockwise(cam):
    pts = np.array([[0.3, -0.1, 0.8], [-0.2, 0.25, 0.6]])
    uv, _ = cam.project_raw(pts)
    up, _ = cam.project_upright(pts)
    np.testing.assert_allclose(up, np.stack([1407 - uv[:, 1], uv[:, 0]], axis=1))
    # Raw +x points down in the upright image.
    assert up[0, 1] > cam.cu


def test_behind_camera_and_outside_image_are_invalid(cam):
    uv, valid = cam.project_raw(np.array([[0.1, 0.1, -1.0], [0.1, 0.1, 0.0], [5.0, 0.0, 0.1]]))
    assert not valid.any()
    assert np.isnan(uv[:2]).all()
    assert uv[2, 0] >= 1408  # off to the right, kept for drawing


def test_fallback_is_undistorted_equidistant():
    cam = Fisheye624.fallback()
    assert (cam.width, cam.height) == (1408, 1408)
    uv, valid = cam.project_raw([0.1, 0.0, 1.0])
    assert valid
    np.testing.assert_allclose(uv, [500 * math.atan(0.1) + 704, 704], atol=1e-9)


def test_camera_is_frozen(cam):
    with pytest.raises(FrozenInstanceError):
        cam.width = 10
    with pytest.raises(ValueError):
        cam.params[0] = 1.0
    with pytest.raises(ValueError):
        Fisheye624(np.zeros(14), 1408, 1408)


def test_read_intrinsics(tmp_path):
    path = tmp_path / "x+cam_intri.json"
    path.write_text(json.dumps([LAPTOP_PARAMS, [1408, 1408]]))
    cam = read_intrinsics(path)
    np.testing.assert_array_equal(cam.params, LAPTOP_PARAMS)
    assert (cam.width, cam.height) == (1408, 1408)


@pytest.mark.parametrize(
    "content",
    [
        "[[1, 2, 3], [1408, 1408]]",  # too few numbers
        json.dumps([LAPTOP_PARAMS[:-1] + ["a"], [1408, 1408]]),
        json.dumps([LAPTOP_PARAMS[:-1] + [float("nan")], [1408, 1408]]),
        json.dumps([LAPTOP_PARAMS, [1408]]),
        json.dumps([LAPTOP_PARAMS, [1408, -5]]),
        json.dumps([LAPTOP_PARAMS, [1408.5, 1408]]),
        json.dumps([[-600.0] + LAPTOP_PARAMS[1:], [1408, 1408]]),
        json.dumps({"f": 600}),
        "not json",
    ],
)
def test_read_intrinsics_rejects_bad_files(tmp_path, content):
    path = tmp_path / "bad+cam_intri.json"
    path.write_text(content)
    with pytest.raises(EgomanError, match="bad\\+cam_intri.json"):
        read_intrinsics(path)


def test_read_intrinsics_missing_file(tmp_path):
    with pytest.raises(EgomanError, match="cannot open"):
        read_intrinsics(tmp_path / "nope.json")


@pytest.mark.parametrize(("content", "message"), [
    (json.dumps([LAPTOP_PARAMS[:-1] + [10**400], [1408, 1408]]), "15 finite numbers"),  # an int no float holds
    (json.dumps([LAPTOP_PARAMS[:-1] + [1e12], [1408, 1408]]), r"within ±1e\+06"),
    (json.dumps([LAPTOP_PARAMS, [1408, 10**9]]), r"\[W, H\] in 1\.\.65536"),
    (json.dumps([LAPTOP_PARAMS, [True, 1408]]), r"\[W, H\]"),
    ("[" * 20_000 + "]" * 20_000, "nested deeper"),
    (" " * (70 << 10), "more than the 64.0 kB|more than the 65536 bytes"),
])
def test_read_intrinsics_refuses_hostile_values_in_one_line(tmp_path, content, message):
    path = tmp_path / "bad+cam_intri.json"
    path.write_text(content)
    with pytest.raises(EgomanError, match=message) as info:
        read_intrinsics(path)
    assert "\n" not in str(info.value)
