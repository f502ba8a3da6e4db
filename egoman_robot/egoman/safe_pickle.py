"""Load EgoMAN prediction pickles without letting them run code.

A pickle can name any importable callable (os.system, builtins.exec, ...) and the
stock unpickler calls it while loading. EgoMAN's files only hold builtin containers
and numpy arrays, so we admit exactly the globals numpy needs to rebuild those.
"""

from __future__ import annotations

import codecs
import pickle
from pathlib import Path

import numpy as np
from numpy._core import multiarray as _multiarray
from numpy._core import numeric as _numeric

from egoman_robot.errors import EgomanError

# Private, so numpy's stubs leave it out; protocol 5 pickles name it all the same.
_FROMBUFFER = _numeric._frombuffer  # type: ignore[attr-defined]


def _empty_bytes() -> bytes:
    """Protocol 2 writes b"" (e.g. an empty array's data) as bytes(); allow only that call."""
    return b""


# (module, name) as written in the pickle -> the object we hand back. Resolving to
# numpy 2 objects ourselves also avoids importing the deprecated numpy.core shim.
_ALLOWED_GLOBALS = {
    ("numpy._core.multiarray", "_reconstruct"): _multiarray._reconstruct,
    ("numpy.core.multiarray", "_reconstruct"): _multiarray._reconstruct,  # numpy 1.x pickles
    ("numpy._core.multiarray", "scalar"): _multiarray.scalar,
    ("numpy.core.multiarray", "scalar"): _multiarray.scalar,
    # Protocol 5 pickles rebuild arrays from out-of-band buffers through _frombuffer.
    ("numpy._core.numeric", "_frombuffer"): _FROMBUFFER,
    ("numpy.core.numeric", "_frombuffer"): _FROMBUFFER,
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("_codecs", "encode"): codecs.encode,  # protocol 2 stores bytes as encode(str, "latin1")
    ("__builtin__", "bytes"): _empty_bytes,
    ("builtins", "bytes"): _empty_bytes,
}


class _NumpyOnlyUnpickler(pickle.Unpickler):
    def __init__(self, file, name: str) -> None:
        super().__init__(file)
        self._name = name

    def find_class(self, module: str, name: str) -> object:
        try:
            return _ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise EgomanError(
                f"refusing to load {self._name}: it asks for {module}.{name}, "
                "and only numpy arrays and builtin containers are allowed"
            ) from None


def _refuse_object_arrays(obj: object, name: str) -> None:
    """Object-dtype arrays can smuggle arbitrary objects past find_class's intent."""
    stack, seen = [obj], set()
    while stack:  # iterative: a deeply nested pickle must not blow the recursion limit
        item = stack.pop()
        if id(item) in seen:
            continue
        seen.add(id(item))
        if isinstance(item, (np.ndarray, np.generic)) and item.dtype.hasobject:
            raise EgomanError(f"refusing to load {name}: it contains an object-dtype numpy array")
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, (list, tuple, set, frozenset)):
            stack.extend(item)


def safe_load_pickle(path: str | Path) -> object:
    """Unpickle `path` allowing only builtin containers and numpy arrays/scalars/dtypes.

    Every failure (missing, truncated, corrupt or malicious file) is an EgomanError.
    """
    name = str(path)
    try:
        with open(path, "rb") as f:
            obj = _NumpyOnlyUnpickler(f, name).load()
    except EgomanError:
        raise
    except OSError as e:
        raise EgomanError(f"cannot open {name}: {e.strerror or e}") from None
    except Exception as e:  # a corrupt pickle can fail in many ways; all mean "bad file"
        raise EgomanError(f"cannot read {name}: not a valid pickle ({type(e).__name__}: {e})") from None
    _refuse_object_arrays(obj, name)
    return obj
