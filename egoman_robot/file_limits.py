"""Ceilings on what an untrusted file may make a reader read, allocate or walk, and the bounded
readers that enforce them. A hostile or damaged file is refused in one line (EgomanError) before
a long wait or a large allocation: sizes are checked before anything is read, array sizes before
any array is built, image dimensions before any pixel is decoded.
"""

from __future__ import annotations

import json
import math
import os
import reprlib
import stat
import warnings
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from egoman_robot.errors import EgomanError

MAX_PICKLE_BYTES = 2 << 30  # prediction, annotation and feature pickles, read whole into memory
# Robot specs and calibrations (YAML), intrinsics (JSON): a few kB each. PyYAML builds about 100 000
# values a second here, so this also bounds how long a hostile YAML file can keep a reader busy.
MAX_CONFIG_BYTES = 64 << 10
MAX_INFO_BYTES = 1 << 20  # a LeRobot dataset's meta/info.json (its features and their names)
MAX_JOURNAL_BYTES = 256 << 20  # an export journal: about 300 bytes an attempt
MAX_NPY_BYTES = 1 << 20  # a past-motion .npy (688 bytes)
MAX_DEPTH_BYTES = 1 << 28  # a depth .npy (256 MiB: a 4096 x 4096 float64 image takes half of it)
MAX_PLAN_BYTES = 1 << 30  # a plan .npz, its arrays uncompressed (a few MB for a minute of motion)
MAX_IMAGE_PIXELS = 50_000_000  # EgoMAN's images are 1408 x 1408 (2 MP)
MAX_COUNT = 1 << 53  # counts and indices in metadata (frames, episodes, seeds): what a float holds exactly
MAX_NESTING = 64  # levels of lists/mappings in a YAML or JSON document (robot specs use 5)
MAX_NODES = 50_000  # values in a YAML or JSON document (aliases counted at each use); a robot spec has ~300

# libyaml's loader when PyYAML has it: the pure-Python one takes ~10 s on a 1 MB document.
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 40, 40, 40
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 4


def shown(value: object) -> str:
    """A value from a file, for a message: one line, short, and cheap to make whatever the value
    (a shared-reference bomb, a 100 000-digit int, a 10 kB string)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # e.g. an int beyond Python's digit limit for str()
        return f"<{type(value).__name__}>"
    return text if len(text) <= 120 else text[:117] + "..."


def _size_text(n: int) -> str:
    return f"{n / (1 << 20):.1f} MB" if n >= 1 << 20 else f"{n} bytes"


def read_bytes(path: str | Path, limit: int, what: str) -> bytes:
    """The whole of a regular file of at most `limit` bytes (devices and pipes never end)."""
    try:
        with open(path, "rb") as fh:
            info = os.fstat(fh.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise EgomanError(f"{what} {path} is not a regular file")
            if info.st_size > limit:
                raise EgomanError(f"{what} {path} is {_size_text(info.st_size)}, more than the {_size_text(limit)} "
                                  f"a {what} may have")
            data = fh.read(info.st_size + 1)  # read(n) reserves n bytes: never the ceiling itself
    except OSError as e:
        raise EgomanError(f"cannot open {what} {path}: {e.strerror or e}") from None
    if len(data) > info.st_size:
        raise EgomanError(f"{what} {path} grew while it was read")
    return data


def check_size(path: str | Path, limit: int, what: str) -> None:
    """Refuse a file over `limit` bytes, or one that is not a regular file, before a reader opens it."""
    try:
        info = os.stat(path)
    except OSError as e:
        raise EgomanError(f"cannot open {what} {path}: {e.strerror or e}") from None
    if not stat.S_ISREG(info.st_mode):
        raise EgomanError(f"{what} {path} is not a regular file")
    if info.st_size > limit:
        raise EgomanError(f"{what} {path} is {_size_text(info.st_size)}, more than the {_size_text(limit)} a {what} may have")


def read_text(path: str | Path, limit: int, what: str) -> str:
    """A UTF-8 text file of at most `limit` bytes."""
    data = read_bytes(path, limit, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise EgomanError(f"{what} {path} is not UTF-8 text (byte {e.start} is {data[e.start]:#04x})") from None


def mapping_problem(raw: object, allowed: set[str], required: set[str], what: str) -> str | None:
    """Why `raw` is not a mapping with only `allowed` keys and all `required` ones, or None."""
    if not isinstance(raw, dict):
        return f"{what} must be a mapping, not {type(raw).__name__}"
    if unknown := set(raw) - allowed:
        return f"{what} has unknown keys {', '.join(sorted(shown(k) for k in unknown))}"
    if missing := required - set(raw):
        return f"{what} lacks {', '.join(sorted(missing))}"
    return None


def check_nesting(obj: object, where: str) -> None:
    """Refuse a document nested deeper than MAX_NESTING or with more than MAX_NODES values. YAML
    aliases are shared, not copied, so a few kB can stand for billions of values: every use is
    counted, before anything walks or prints them."""
    containers = (dict, list, tuple, set, frozenset)
    stack: list[tuple[Any, int]] = [(obj, 0)] if isinstance(obj, containers) else []
    nodes = 1
    while stack:
        item, depth = stack.pop()
        children = list(item.values()) if isinstance(item, dict) else list(item)
        nodes += 2 * len(children) if isinstance(item, dict) else len(children)  # keys are scalars (YAML, JSON)
        if nodes > MAX_NODES:
            raise EgomanError(f"{where}: more than {MAX_NODES} values (aliases counted at each use)")
        inner = [(child, depth + 1) for child in children if isinstance(child, containers)]
        if inner and depth + 1 >= MAX_NESTING:
            raise EgomanError(f"{where}: nested deeper than {MAX_NESTING} levels")
        stack.extend(inner)


def read_yaml(path: str | Path, what: str, limit: int = MAX_CONFIG_BYTES) -> Any:
    """A YAML document (safe tags only: never an object constructed from the file), bounded in
    size, nesting and values."""
    text = read_text(path, limit, what)
    try:
        data = yaml.load(text, Loader=_YAML_LOADER)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as e:
        raise EgomanError(f"{what} {path}: invalid YAML: {' '.join(str(e).split())}") from None
    except RecursionError:  # the pure-Python loader recurses per level
        raise EgomanError(f"{what} {path}: nested deeper than {MAX_NESTING} levels") from None
    check_nesting(data, f"{what} {path}")
    return data


def parse_json(text: str, where: str) -> Any:
    """JSON text, bounded in nesting and values (json recurses per level)."""
    try:
        data = json.loads(text)
    except RecursionError:
        raise EgomanError(f"{where}: nested deeper than {MAX_NESTING} levels") from None
    except ValueError as e:
        raise EgomanError(f"{where}: not valid JSON ({e})") from None
    check_nesting(data, where)
    return data


def read_json(path: str | Path, what: str, limit: int = MAX_CONFIG_BYTES) -> Any:
    return parse_json(read_text(path, limit, what), f"{what} {path}")


def finite_number(x: object) -> float | None:
    """x as a float if it is a finite int or float (not a bool, not an int too large for a float)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    try:
        value = float(x)
    except OverflowError:
        return None
    return value if math.isfinite(value) else None


# ---------------------------------------------------------------- arrays (.npy)

_NUMERIC_KINDS = "biuf"


def read_npy(fh: IO[bytes], where: str, max_bytes: int, shape: tuple[int, ...] | None = None,
             kinds: str = _NUMERIC_KINDS) -> np.ndarray:
    """One .npy array from an open binary file: its header is read and checked (a plain dtype of
    one of `kinds`, numbers by default; at most `max_bytes` of data; `shape` if given) before any
    data is, so a header that claims terabytes costs nothing. Never unpickles."""
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            claimed, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            claimed, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise EgomanError(f"{where}: .npy format version {version[0]}.{version[1]} is not read here")
    except EgomanError:
        raise
    except Exception as e:  # numpy parses the header as Python literals (tokenize, ast): any failure is damage
        raise EgomanError(f"{where}: not a plain numpy array ({type(e).__name__}: {' '.join(str(e).split())[:200]})") from None
    if dtype.kind not in kinds or dtype.fields is not None or dtype.subdtype is not None:
        what = "numbers" if kinds == _NUMERIC_KINDS else f"kind {'/'.join(kinds)}"
        raise EgomanError(f"{where}: not a plain numpy array of {what} (dtype {dtype})")
    if shape is not None and tuple(claimed) != shape:
        raise EgomanError(f"{where}: has shape {tuple(claimed)}, expected {shape}")
    count = math.prod(claimed)
    nbytes = count * dtype.itemsize
    if nbytes > max_bytes:
        raise EgomanError(f"{where}: an array of shape {tuple(claimed)} {dtype} would take {_size_text(nbytes)}, "
                          f"more than the {_size_text(max_bytes)} it may have")
    data = fh.read(nbytes)
    if len(data) != nbytes:
        raise EgomanError(f"{where}: truncated (its array needs {nbytes} bytes, the file holds {len(data)})")
    array = np.frombuffer(bytearray(data), dtype=dtype, count=count)  # bytearray: a writable array
    return array.reshape(claimed, order="F" if fortran else "C")


# ---------------------------------------------------------------- images


def read_rgb(path: str | Path) -> np.ndarray:
    """An image file as (H, W, 3) uint8, refused in one line if unreadable or over MAX_IMAGE_PIXELS
    (its dimensions are read from the header, before any pixel is decoded)."""
    from PIL import Image

    with warnings.catch_warnings():
        warnings.simplefilter("error", Image.DecompressionBombWarning)  # PIL's own ceiling: refuse, never warn
        try:
            with Image.open(path) as im:  # lazy: reads the header only
                _check_pixels(path, *im.size)
                return np.asarray(im.convert("RGB"))
        except EgomanError:
            raise
        except (Image.DecompressionBombError, Image.DecompressionBombWarning) as e:
            raise EgomanError(f"image {path} is too large to decode ({e})") from None
        except OSError as e:
            raise EgomanError(f"cannot read image {path}: {e.strerror or e}") from None
        except Exception as e:  # PIL's decoders fail in many ways on damaged files; all mean "bad image"
            raise EgomanError(f"cannot read image {path}: {type(e).__name__}: {' '.join(str(e).split())[:200]}") from None


def image_dimensions(path: str | Path) -> tuple[int, int]:
    """(width, height) of an image file from its header, with read_rgb's checks."""
    from PIL import Image

    with warnings.catch_warnings():
        warnings.simplefilter("error", Image.DecompressionBombWarning)
        try:
            with Image.open(path) as im:
                width, height = im.size
        except (Image.DecompressionBombError, Image.DecompressionBombWarning) as e:
            raise EgomanError(f"image {path} is too large to decode ({e})") from None
        except OSError as e:
            raise EgomanError(f"cannot read image {path}: {e.strerror or e}") from None
        except Exception as e:
            raise EgomanError(f"cannot read image {path}: {type(e).__name__}: {' '.join(str(e).split())[:200]}") from None
    _check_pixels(path, width, height)
    return width, height


def _check_pixels(path: str | Path, width: int, height: int) -> None:
    if width * height > MAX_IMAGE_PIXELS:
        raise EgomanError(f"image {path} is {width} x {height} pixels ({width * height / 1e6:.0f} MP), more than "
                          f"the {MAX_IMAGE_PIXELS / 1e6:.0f} MP an image may have")
