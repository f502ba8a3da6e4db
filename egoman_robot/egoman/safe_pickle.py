"""Load EgoMAN prediction pickles without letting them run code or allocate more than they hold.

A pickle can name any importable callable (os.system, builtins.exec, ...) and the
stock unpickler calls it while loading. EgoMAN's files only hold builtin containers
and numpy arrays, so we admit exactly the globals numpy needs to rebuild those, each
behind a wrapper that checks its arguments.

A pickle's length fields and array headers are claims, not facts: one flipped byte can make
the C unpickler reserve and clear gigabytes (a LONG_BINPUT memo index sizes its memo table,
a BINBYTES length is allocated before it is read) or turn numpy's float64 dtype itself into
a broken one (a dtype rebuilt without its copy flag is the global one). So the file is read
whole into memory (at most MAX_PICKLE_BYTES) and loaded by the pure-Python unpickler, whose
memo is a dict and whose reads stop at the end of the data, with two opcodes checked:
BYTEARRAY8 (allocated before it is read), and BUILD, allowed only on the arrays and dtypes
our wrappers made, with a state that numpy itself would write (an array's data bytes exactly
its shape times its itemsize; a dtype's state its own, byte order aside).
"""

from __future__ import annotations

import codecs
import io
import math
import pickle
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
from numpy._core import multiarray as _multiarray
from numpy._core import numeric as _numeric

from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import MAX_PICKLE_BYTES, read_bytes, shown

# Private, so numpy's stubs leave it out; protocol 5 pickles name it all the same.
_FROMBUFFER = _numeric._frombuffer  # type: ignore[attr-defined]
_MAX_NDIM = 64  # numpy's own limit
_DTYPE_KINDS = "biufcSU"  # plain numbers, bytes and strings: no objects, records, subarrays or dates
_BYTE_ORDERS = ("<", ">", "|", "=")


class _NdarrayToken:
    """What `numpy.ndarray` resolves to: the type argument of _reconstruct, never a callable
    (ndarray(shape) would allocate any shape a file names)."""

    def __repr__(self) -> str:
        return "numpy.ndarray"


_NDARRAY = _NdarrayToken()


def _empty_bytes() -> bytes:
    """Protocol 2 writes b"" (e.g. an empty array's data) as bytes(); allow only that call."""
    return b""


def _latin1(text: str, encoding: str = "latin1") -> bytes:
    """Protocol 2 stores bytes as _codecs.encode(str, "latin1"); no other codec."""
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise ValueError(f"_codecs.encode is allowed for latin1 text only, not {shown(encoding)}")
    return codecs.encode(text, "latin1")


class _NumpyOnlyUnpickler(pickle._Unpickler):
    dispatch: ClassVar[dict[int, Callable[[Any], None]]] = dict(pickle._Unpickler.dispatch)
    # Set by pickle._Unpickler.load (typeshed leaves them out).
    stack: list[Any]
    read: Callable[[int], bytes]
    append: Callable[[Any], None]

    def __init__(self, data: bytes, name: str) -> None:
        super().__init__(io.BytesIO(data))
        self._name = name
        self._size = len(data)
        self._unbuilt: dict[int, np.ndarray] = {}  # arrays from _reconstruct awaiting their one BUILD
        self._built_dtypes: set[int] = set()
        # (module, name) as written in the pickle -> the object we hand back. Resolving to numpy 2
        # objects ourselves also avoids importing the deprecated numpy.core shim.
        self._globals: dict[tuple[str, str], object] = {
            ("numpy", "ndarray"): _NDARRAY,
            ("numpy", "dtype"): self._dtype,
            ("_codecs", "encode"): _latin1,
            ("__builtin__", "bytes"): _empty_bytes,
            ("builtins", "bytes"): _empty_bytes,
        }
        for module in ("numpy._core", "numpy.core"):  # numpy 2, numpy 1.x pickles
            self._globals[(f"{module}.multiarray", "_reconstruct")] = self._reconstruct
            self._globals[(f"{module}.multiarray", "scalar")] = self._scalar
            # Protocol 5 pickles rebuild arrays from buffers through _frombuffer.
            self._globals[(f"{module}.numeric", "_frombuffer")] = self._frombuffer

    def refuse(self, problem: str) -> EgomanError:
        return EgomanError(f"refusing to load {self._name}: {problem}")

    def find_class(self, module: str, name: str) -> object:
        try:
            return self._globals[(module, name)]
        except KeyError:
            raise EgomanError(
                f"refusing to load {self._name}: it asks for {module}.{name}, "
                "and only numpy arrays and builtin containers are allowed"
            ) from None

    # -- the numpy globals, with their arguments checked

    def _checked_dtype(self, dtype: object) -> np.dtype:
        if not isinstance(dtype, np.dtype):
            raise self.refuse(f"an array's dtype is a {type(dtype).__name__}")
        if dtype.hasobject:
            raise self.refuse("it contains an object-dtype numpy array")
        if dtype.kind not in _DTYPE_KINDS or dtype.fields is not None or dtype.subdtype is not None:
            raise self.refuse(f"it holds a numpy dtype {dtype}, and only plain numbers and strings are allowed")
        return dtype

    def _dtype(self, spec: object, align: object = False, copy: object = True) -> np.dtype:
        if not isinstance(spec, str):
            raise self.refuse(f"numpy.dtype of a {type(spec).__name__}")
        try:
            # Always a copy: BUILD sets the state of the dtype it gets, and without the copy that
            # would be numpy's own float64.
            dtype = np.dtype(spec, align=bool(align), copy=True)
        except (TypeError, ValueError) as e:
            raise self.refuse(f"numpy.dtype({shown(spec)}) fails ({e})") from None
        return self._checked_dtype(dtype)

    def _nbytes(self, shape: object, dtype: np.dtype, what: str) -> int:
        """The bytes an array of `shape` needs, refused beyond what the file holds."""
        if (not isinstance(shape, tuple) or len(shape) > _MAX_NDIM
                or not all(isinstance(d, int) and not isinstance(d, bool) and 0 <= d < 1 << 62 for d in shape)):
            raise self.refuse(f"{what} has the shape {shown(shape)}")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > self._size:
            raise self.refuse(f"{what} of shape {shape} {dtype} would need {nbytes} bytes, the file has {self._size}")
        return nbytes

    def _reconstruct(self, subtype: object, shape: object, dtype: object) -> np.ndarray:
        if subtype is not _NDARRAY:
            raise self.refuse("_reconstruct of something other than numpy.ndarray")
        if isinstance(dtype, bytes):  # numpy writes b"b" here
            dtype = self._dtype(dtype.decode("latin1"))
        checked = self._checked_dtype(dtype)
        self._nbytes(shape, checked, "an array")
        array = cast(np.ndarray, _multiarray._reconstruct(np.ndarray, shape, checked))
        self._unbuilt[id(array)] = array
        return array

    def _scalar(self, dtype: object, data: object = None) -> object:
        checked = self._checked_dtype(dtype)
        if not isinstance(data, bytes) or len(data) != checked.itemsize:
            raise self.refuse(f"a numpy {checked} scalar needs {checked.itemsize} bytes of data")
        return _multiarray.scalar(checked, data)

    def _frombuffer(self, buffer: object, dtype: object, shape: object, order: object) -> np.ndarray:
        checked = self._checked_dtype(dtype)
        if not isinstance(buffer, (bytes, bytearray)) or order not in ("C", "F"):
            raise self.refuse("an array buffer that is not plain bytes")
        if self._nbytes(shape, checked, "an array") != len(buffer):
            raise self.refuse(f"an array of shape {shape} {checked} has {len(buffer)} bytes of data")
        return cast(np.ndarray, _FROMBUFFER(buffer, checked, shape, order))

    # -- the opcodes that would allocate or mutate by a claim

    def load_bytearray8(self) -> None:
        (n,) = struct.unpack("<Q", self.read(8))
        if n > self._size:  # the stock loader allocates n bytes before reading them
            raise self.refuse(f"a bytearray of {n} bytes, the file has {self._size}")
        data = self.read(n)
        if len(data) != n:
            raise pickle.UnpicklingError("pickle data was truncated")
        self.append(bytearray(data))

    dispatch[pickle.BYTEARRAY8[0]] = load_bytearray8

    def load_build(self) -> None:
        state = self.stack.pop()
        inst = self.stack[-1]
        if isinstance(inst, np.ndarray) and self._unbuilt.pop(id(inst), None) is inst:
            self._build_array(inst, state)
        elif isinstance(inst, np.dtype) and id(inst) not in self._built_dtypes:
            self._build_dtype(inst, state)
        else:  # containers and numpy scalars never need BUILD; a second BUILD would change a built object
            raise self.refuse(f"it sets the state of a {type(inst).__name__}")

    dispatch[pickle.BUILD[0]] = load_build

    def _build_array(self, array: np.ndarray, state: object) -> None:
        if isinstance(state, tuple) and len(state) == 5 and state[0] == 1:
            state = state[1:]
        if not (isinstance(state, tuple) and len(state) == 4):
            raise self.refuse("an array state that numpy does not write")
        shape, dtype, fortran, data = state
        checked = self._checked_dtype(dtype)
        nbytes = self._nbytes(shape, checked, "an array")
        if not isinstance(fortran, bool) or not isinstance(data, bytes) or len(data) != nbytes:
            size = len(data) if isinstance(data, (bytes, bytearray, str)) else type(data).__name__
            raise self.refuse(f"an array of shape {shape} {checked} needs {nbytes} bytes of data, it has {size}")
        cast(Any, array).__setstate__((1, shape, checked, fortran, data))

    def _build_dtype(self, dtype: np.dtype, state: object) -> None:
        # The only state allowed is the dtype's own (as numpy writes it), byte order aside.
        order = state[1] if isinstance(state, tuple) and len(state) > 1 else None
        expected = dtype.newbyteorder(order).__reduce__()[2] if order in _BYTE_ORDERS else None
        if not _same_state(state, expected):
            raise self.refuse(f"a numpy dtype state {shown(state)} that does not match its dtype {dtype}")
        cast(Any, dtype).__setstate__(state)
        self._built_dtypes.add(id(dtype))


def _same_state(state: object, expected: Any) -> bool:
    """Equal tuples of the same types (True == 1, but a flag given as True is not numpy's)."""
    return (isinstance(state, tuple) and isinstance(expected, tuple) and len(state) == len(expected)
            and all(type(a) is type(b) and a == b for a, b in zip(state, expected)))


_CONTAINERS = (dict, list, tuple, set, frozenset)
_LEAVES = (str, bytes, int, float, bool, type(None))  # nothing to look into (the bulk of a file)


def _refuse_object_arrays(obj: object, name: str) -> None:
    """Object-dtype arrays can smuggle arbitrary objects past find_class's intent (the dtype
    wrappers already refuse them; this is the last word)."""
    stack, seen = [obj], set()
    while stack:  # iterative: a deeply nested pickle must not blow the recursion limit
        item = stack.pop()
        if isinstance(item, _CONTAINERS):
            if id(item) in seen:
                continue
            seen.add(id(item))
            children = [*item.keys(), *item.values()] if isinstance(item, dict) else item
            stack.extend(child for child in children if not isinstance(child, _LEAVES))
        elif isinstance(item, (np.ndarray, np.generic)) and item.dtype.hasobject:
            raise EgomanError(f"refusing to load {name}: it contains an object-dtype numpy array")
        elif isinstance(item, _NdarrayToken):
            raise EgomanError(f"refusing to load {name}: it holds numpy.ndarray itself")


def safe_load_pickle(path: str | Path) -> object:
    """Unpickle `path` allowing only builtin containers and numpy arrays/scalars/dtypes, no
    array larger than the file and no file larger than MAX_PICKLE_BYTES.

    Every failure (missing, truncated, corrupt, oversized or malicious file) is an EgomanError.
    """
    name = str(path)
    data = read_bytes(path, MAX_PICKLE_BYTES, "pickle")
    try:
        obj = _NumpyOnlyUnpickler(data, name).load()
    except EgomanError:
        raise
    except Exception as e:  # a corrupt pickle can fail in many ways; all mean "bad file"
        detail = " ".join(str(e).split())[:200]
        raise EgomanError(f"cannot read {name}: not a valid pickle ({type(e).__name__}: {detail})") from None
    _refuse_object_arrays(obj, name)
    return obj
