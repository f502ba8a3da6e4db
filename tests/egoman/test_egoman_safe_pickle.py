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


# ---- bounded resources: what a byte-mutated file may make the reader allocate (issue 14)

_RECORDS = [{"intention": "x", "ori_pred_wrist_pose": np.ones((10, 50, 18), np.float32), "emb": [0.5] * 8}]


def _hostile_pickles() -> dict[str, bytes]:
    """Length fields and indices flipped the way one byte of a real prediction file can be."""
    blob = pickle.dumps(_RECORDS, protocol=4)
    data_at = blob.index(np.ones((10, 50, 18), np.float32).tobytes()) - 4  # BINBYTES' 4-byte length
    cases = {
        "binbytes_length": blob[:data_at] + (0xFFFFFFF0).to_bytes(4, "little") + blob[data_at + 4:],
        "frame_length": blob[:3] + (1 << 40).to_bytes(8, "little") + blob[11:],
        # A memo index sizes the C unpickler's memo table: 2^31 entries, cleared, are 16 GB.
        "long_binput": b"\x80\x04K\x01r\xff\xff\xff\x7f.",
        "binbytes8": b"\x80\x04\x8e" + (1 << 62).to_bytes(8, "little") + b"xx.",
        "bytearray8": b"\x80\x05\x96" + (1 << 40).to_bytes(8, "little") + b"xx.",
        "binunicode8": b"\x80\x04\x8d" + (1 << 40).to_bytes(8, "little") + b"xx.",
    }
    shape = blob.index(b"K\nK2K\x12\x87")  # the array's shape (10, 50, 18) in its BUILD state
    cases["array_shape"] = blob[:shape] + b"J\x00\x00\x00\x40K2K\x12\x87" + blob[shape + 7:]
    return cases


def test_flipped_length_fields_are_refused_fast_and_small(tmp_path):
    """In a fresh interpreter (its peak RSS is this case's alone): every case read or refused in
    one line within 2 s, the peak RSS growing less than 200 MB (the C unpickler reserved 4 GB
    for the BINBYTES length and cleared 16 GB for the memo index)."""
    import json
    import sys

    paths = {}
    for name, blob in _hostile_pickles().items():
        paths[name] = str(tmp_path / f"{name}.pkl")
        (tmp_path / f"{name}.pkl").write_bytes(blob)
    script = f"""
import json, resource, time
from egoman_robot.egoman.safe_pickle import safe_load_pickle
from egoman_robot.errors import EgomanError
out = {{}}
for name, path in {paths!r}.items():
    before, start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, time.perf_counter()
    try:
        safe_load_pickle(path)
        result = "read"
    except EgomanError as e:
        result = str(e)
    out[name] = [result, time.perf_counter() - start, (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) * 1024]
print(json.dumps(out))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    results = json.loads(done.stdout)
    for name, (result, seconds, growth) in results.items():
        assert seconds < 2.0 and growth < 200e6, (name, result, seconds, growth)
        assert "\n" not in result
    # Valid pickles after all: the memo is a dict; a frame is read up to the end of the data.
    assert results["long_binput"][0] == results["frame_length"][0] == "read"
    for name in ("binbytes_length", "binbytes8", "bytearray8", "binunicode8", "array_shape"):
        assert results[name][0] != "read", name
    assert "would need" in results["array_shape"][0]


def test_a_dtype_rebuilt_without_its_copy_flag_leaves_numpy_alone(tmp_path):
    # ('f8', False, True) -> ('f8', False, False): the stock loader then sets the state of numpy's
    # own float64, so a flipped flags byte would break every float64 array of the process.
    blob = pickle.dumps(np.zeros(3), protocol=4).replace(b"f8\x94\x89\x88", b"f8\x94\x89\x89")
    blob = blob.replace(b"J\xff\xff\xff\xffK\x00t", b"J\xff\xff\xff\xffK\x10t")  # and its flags changed
    path = tmp_path / "dtype.pkl"
    path.write_bytes(blob)
    with pytest.raises(EgomanError, match="dtype state"):
        safe_load_pickle(path)
    assert np.dtype("f8").flags == 0 and np.zeros(3).sum() == 0.0


def test_array_data_must_match_its_shape(tmp_path):
    blob = pickle.dumps(np.zeros((2, 3)), protocol=2).replace(b"K\x02K\x03\x86", b"K\x02K\x04\x86")
    path = tmp_path / "shape.pkl"
    path.write_bytes(blob)
    with pytest.raises(EgomanError, match=r"shape \(2, 4\) float64 needs 64 bytes of data, it has 48"):
        safe_load_pickle(path)


@pytest.mark.parametrize("call", ["ndarray", "reconstruct"])
def test_no_global_allocates_what_the_file_does_not_hold(tmp_path, call):
    if call == "ndarray":  # numpy.ndarray((2**33,)) itself: not a callable here
        blob = b"\x80\x02cnumpy\nndarray\nJ\x00\x00\x00\x02\x85\x85R."
    else:  # _reconstruct(ndarray, (2**30,), b"b"): a gigabyte array from a 70-byte file
        blob = (b"\x80\x02cnumpy._core.multiarray\n_reconstruct\ncnumpy\nndarray\nJ\x00\x00\x00\x40\x85"
                b"C\x01b\x87R.")
    path = tmp_path / "alloc.pkl"
    path.write_bytes(blob)
    with pytest.raises(EgomanError):
        safe_load_pickle(path)


def test_files_over_the_ceiling_and_devices_are_refused_unread(tmp_path, monkeypatch):
    import egoman_robot.egoman.safe_pickle as sp

    path = tmp_path / "big.pkl"
    path.write_bytes(pickle.dumps(_RECORDS, protocol=4))
    monkeypatch.setattr(sp, "MAX_PICKLE_BYTES", 1000)
    with pytest.raises(EgomanError, match=r"big\.pkl is 36\.?\d* ?\w*.*more than the 1000 bytes"):
        safe_load_pickle(path)
    with pytest.raises(EgomanError, match="not a regular file"):
        safe_load_pickle("/dev/zero")
