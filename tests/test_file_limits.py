"""egoman_robot/file_limits.py: the bounded readers every file reader goes through (issue 14)."""

import io
import zlib

import numpy as np
import pytest
from PIL import Image

import egoman_robot.file_limits as fl
from egoman_robot.errors import EgomanError


def test_read_bytes_refuses_big_files_devices_and_missing_ones(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"x" * 100)
    assert fl.read_bytes(path, 100, "thing") == b"x" * 100
    with pytest.raises(EgomanError, match=r"thing .*f\.bin is 100 bytes, more than the 99 bytes a thing may have"):
        fl.read_bytes(path, 99, "thing")
    with pytest.raises(EgomanError, match="not a regular file"):
        fl.read_bytes("/dev/zero", 100, "thing")
    with pytest.raises(EgomanError, match="cannot open thing"):
        fl.read_bytes(tmp_path / "absent", 100, "thing")


def test_text_must_be_utf8(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(EgomanError, match=r"not UTF-8 text \(byte 9 is 0xe9\)"):
        fl.read_yaml(path, "robot file")


@pytest.mark.parametrize(("text", "message"), [
    ("a: " + "[" * 100 + "]" * 100, "nested deeper than 64 levels"),
    ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")), "more than 50000 values"),
    ("a: [unclosed", "invalid YAML"),
    ("a: !!python/object:os.system [ls]", "invalid YAML"),  # safe tags only
])
def test_hostile_yaml_is_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / "x.yaml"
    path.write_text(text)
    with pytest.raises(EgomanError, match=message) as info:
        fl.read_yaml(path, "robot file")
    assert "\n" not in str(info.value)


def test_yaml_over_the_ceiling_is_refused_before_parsing(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("a: [" + "1, " * fl.MAX_CONFIG_BYTES + "1]")
    with pytest.raises(EgomanError, match="more than the 64.0 ?k?B|more than the 65536 bytes"):
        fl.read_yaml(path, "robot file")


def test_deep_json_is_refused(tmp_path):
    path = tmp_path / "x.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(EgomanError, match="nested deeper"):
        fl.read_json(path, "intrinsics file", limit=1 << 20)


def test_finite_number_and_shown():
    assert fl.finite_number(3) == 3.0 and fl.finite_number(2.5) == 2.5
    for bad in (True, None, "1", float("nan"), float("inf"), 10**400, [1]):
        assert fl.finite_number(bad) is None
    shared: list = [1]
    for _ in range(40):
        shared = [shared] * 10  # 10^40 leaves if printed in full
    for value in (shared, 10**4000, "line\nbreak" * 1000, {"k": "\x00"}):
        text = fl.shown(value)
        assert "\n" not in text and len(text) < 200


def _npy(array: np.ndarray) -> bytes:
    sink = io.BytesIO()
    np.save(sink, array, allow_pickle=True)
    return sink.getvalue()


def test_read_npy_checks_the_header_before_reading_data():
    data = _npy(np.zeros((5, 2, 7)))
    assert fl.read_npy(io.BytesIO(data), "m.npy", 1 << 20, shape=(5, 2, 7)).shape == (5, 2, 7)
    code = data.replace(b"'shape': (5, 2, 7)", b"'shape': (10**9,)".ljust(18))  # not a literal: never evaluated
    with pytest.raises(EgomanError, match="not a plain numpy array"):
        fl.read_npy(io.BytesIO(code), "m.npy", 1 << 20)
    claim = data.replace(b"'shape': (5, 2, 7)", b"'shape': (9000000,)")
    with pytest.raises(EgomanError, match=r"\(9000000,\) float64 would take 68.7 MB, more than the 1.0 MB"):
        fl.read_npy(io.BytesIO(claim), "m.npy", 1 << 20)
    with pytest.raises(EgomanError, match="not a plain numpy array of numbers"):
        fl.read_npy(io.BytesIO(_npy(np.array([None, 1], dtype=object))), "m.npy", 1 << 20)
    with pytest.raises(EgomanError, match="truncated"):
        fl.read_npy(io.BytesIO(data[:-8]), "m.npy", 1 << 20)
    with pytest.raises(EgomanError, match="not a plain numpy array"):
        fl.read_npy(io.BytesIO(b"PK\x03\x04 a zip, not an npy"), "m.npy", 1 << 20)


def _png_claiming(width: int, height: int) -> bytes:
    sink = io.BytesIO()
    Image.new("RGB", (1, 1)).save(sink, format="PNG")
    b = bytearray(sink.getvalue())
    b[16:24] = width.to_bytes(4, "big") + height.to_bytes(4, "big")
    b[29:33] = zlib.crc32(bytes(b[12:29])).to_bytes(4, "big")
    return bytes(b)


def test_images_are_refused_by_their_header_over_the_pixel_ceiling(tmp_path):
    path = tmp_path / "big.png"
    path.write_bytes(_png_claiming(12_000, 12_000))  # 144 MP: PIL alone would only warn
    with pytest.raises(EgomanError, match=r"too large to decode \(Image size \(144000000 pixels\)"):
        fl.read_rgb(path)
    path.write_bytes(_png_claiming(8000, 8000))  # 64 MP: under PIL's ceiling, over ours
    with pytest.raises(EgomanError, match=r"8000 x 8000 pixels \(64 MP\), more than the 50 MP"):
        fl.read_rgb(path)
    with pytest.raises(EgomanError, match="64 MP"):
        fl.image_dimensions(path)


@pytest.mark.parametrize("pixels", [300, 1000])  # PIL's warning (over its ceiling) and its error (over twice it)
def test_pil_decompression_bombs_become_one_line_errors(tmp_path, monkeypatch, pixels):
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 200)
    path = tmp_path / "im.png"
    Image.new("RGB", (pixels, 1)).save(path)
    with pytest.raises(EgomanError, match="too large to decode") as info:
        fl.read_rgb(path)
    assert "\n" not in str(info.value)


def test_damaged_images_are_refused(tmp_path):
    path = tmp_path / "im.jpg"
    Image.new("RGB", (64, 48), (200, 10, 10)).save(path)
    assert fl.read_rgb(path).shape == (48, 64, 3) and fl.image_dimensions(path) == (64, 48)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(EgomanError, match="cannot read image"):
        fl.read_rgb(path)
    path.write_bytes(b"not an image")
    with pytest.raises(EgomanError, match="cannot read image"):
        fl.read_rgb(path)
