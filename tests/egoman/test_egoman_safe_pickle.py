import builtins
import os
import pickle
import subprocess

import numpy as np
import pytest

from egoman_robot.egoman.safe_pickle import safe_load_pickle
from egoman_robot.errors import EgomanError


class _Payload:
    """Runs `call(*args)` when unpickled by a normal unpickler."""

    def __init__(self, call, args):
        self.call, self.args = call, args

    def __reduce__(self):
        return self.call, self.args


def _payloads(marker):
    return {
        "os.system": _Payload(os.system, (f"touch {marker}",)),
        "builtins.exec": _Payload(builtins.exec, (f"open({str(marker)!r}, 'w').close()",)),
        "subprocess.call": _Payload(subprocess.call, (["touch", str(marker)],)),
    }


@pytest.mark.parametrize("kind", ["os.system", "builtins.exec", "subprocess.call"])
@pytest.mark.parametrize("protocol", [2, 4, 5])
def test_code_running_pickle_is_refused(tmp_path, kind, protocol):
    marker = tmp_path / "pwned"
    payload = _payloads(marker)[kind]
    # Hide it inside an otherwise plausible prediction list.
    path = tmp_path / "predictions.pkl"
    records = [{"intention": "x", "pre_wrist_pose": np.zeros((5, 18)), "evil": payload}]
    path.write_bytes(pickle.dumps(records, protocol))
    with pytest.raises(EgomanError, match=r"refusing to load .*predictions\.pkl: it asks for") as err:
        safe_load_pickle(path)
    assert "\n" not in str(err.value)
    assert not marker.exists()


def test_refusal_names_the_global(tmp_path):
    path = tmp_path / "p.pkl"
    path.write_bytes(pickle.dumps(_Payload(os.system, ("true",))))
    with pytest.raises(EgomanError, match=r"it asks for posix\.system, and only numpy arrays"):
        safe_load_pickle(path)


def test_object_dtype_array_is_refused(tmp_path):
    path = tmp_path / "obj.pkl"
    path.write_bytes(pickle.dumps({"a": [np.array([1, "two", None], dtype=object)]}, protocol=4))
    with pytest.raises(EgomanError, match="object-dtype"):
        safe_load_pickle(path)


@pytest.mark.parametrize("protocol", [2, 4, 5])
def test_numpy_and_builtins_load(tmp_path, protocol):
    data = [
        {
            "arr": np.arange(12, dtype=np.float32).reshape(3, 4),
            "empty": np.zeros((0, 3)),
            "scalar": np.float64(2.5),
            "dtype": np.dtype("int16"),
            "misc": (1, "s", b"bytes", b"", None, True, [2.0]),
        }
    ]
    path = tmp_path / "ok.pkl"
    path.write_bytes(pickle.dumps(data, protocol))
    (out,) = safe_load_pickle(path)
    np.testing.assert_array_equal(out["arr"], data[0]["arr"])
    assert out["arr"].dtype == np.float32
    assert out["empty"].shape == (0, 3)
    assert out["scalar"] == 2.5 and isinstance(out["scalar"], np.float64)
    assert out["dtype"] == np.dtype("int16")
    assert out["misc"] == data[0]["misc"]


def test_truncated_and_garbage_files_are_refused(tmp_path):
    blob = pickle.dumps([{"x": np.zeros((10, 50, 18))}], protocol=4)
    bad = {"cut.pkl": blob[: len(blob) // 2], "junk.pkl": b"\x00garbage" * 10, "empty.pkl": b""}
    for name, content in bad.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(EgomanError, match=f"cannot read .*{name}"):
            safe_load_pickle(path)


def test_missing_file(tmp_path):
    with pytest.raises(EgomanError, match="cannot open"):
        safe_load_pickle(tmp_path / "nope.pkl")


def test_bytes_global_only_rebuilds_empty_bytes(tmp_path):
    # Protocol 2 needs builtins.bytes for b""; it must not become a general allocator.
    path = tmp_path / "alloc.pkl"
    path.write_bytes(pickle.dumps(_Payload(bytes, (5,)), protocol=2))
    with pytest.raises(EgomanError, match="cannot read"):
        safe_load_pickle(path)
