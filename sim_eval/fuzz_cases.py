"""Hostile files for every file reader: byte and structure mutations of real files, shared by
tests/fuzz/test_fuzz_readers.py (a few hundred cases through hypothesis) and
sim_eval/fuzz_readers.py (10 000 and more).

    case = make_case("prediction_bytes", random.Random(7))   # any random.Random: hypothesis's too
    outcome = run_case(case, folder)                          # "ok", "refused" or "crash"

Each reader has a generator (a Random -> a Case: the files to write, and what was done to
them) and a call of the real reader on the written folder. Seeds come from real files: the
official EgoMAN examples beside the repository (shared/egoman_examples, never copied in), the
shipped checkpoint and robot and calibration YAMLs, and a plan, a journal and a dataset's
info.json written with the code's own writers. A reader may accept a case (the mutation left
a valid file) or refuse it with an EgomanError; anything else is a crash.
"""

from __future__ import annotations

import io
import json
import math
import pickle
import pickletools
import random
import resource
import tempfile
import time
import traceback
import tracemalloc
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
EXAMPLES_DIR = REPO.parent / "shared" / "egoman_examples"
CHECKPOINT = REPO / "assets" / "checkpoints" / "egoman_small.pt"
ROBOTS = ("panda", "ur5e", "panda_bimanual")


@dataclass
class Case:
    reader: str
    kind: str  # what was done to the seed file(s), e.g. "byte flips at [9650]"
    files: dict[str, bytes]  # path relative to the case folder -> content

    def write(self, folder: Path) -> Path:
        for name, data in self.files.items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_bytes(data)
        return folder


@dataclass
class Outcome:
    status: str  # "ok" (read), "refused" (EgomanError), "crash" (anything else)
    seconds: float
    message: str = ""
    traced_peak_bytes: int = 0  # tracemalloc's peak during the read (Python and numpy allocations)
    rss_growth_bytes: int = 0  # growth of this process's peak RSS during the read
    traceback: str = ""


# ---------------------------------------------------------------- seeds (real files), made once


@cache
def _examples() -> list[dict[str, bytes]]:
    """Each official example's files: result pickle, intrinsics, past motion, image (and its stem)."""
    if not EXAMPLES_DIR.is_dir():
        raise FileNotFoundError(f"the official EgoMAN examples are not at {EXAMPLES_DIR}")
    out = []
    for pkl in sorted(EXAMPLES_DIR.glob("*_result.pkl")):
        stem = pkl.name[: -len("_result.pkl")]
        out.append({"pkl": pkl.read_bytes(), "stem": stem.encode(),
                    "json": (EXAMPLES_DIR / f"{stem}+cam_intri.json").read_bytes(),
                    "npy": (EXAMPLES_DIR / f"{stem}+past_motion.npy").read_bytes(),
                    "jpg": (EXAMPLES_DIR / f"{stem}.jpg").read_bytes()})
    return out


@cache
def _records(i: int) -> list:
    from egoman_robot.egoman.safe_pickle import safe_load_pickle

    with _tmp() as folder:
        (folder / "x.pkl").write_bytes(_examples()[i]["pkl"])
        data = safe_load_pickle(folder / "x.pkl")
    return data if isinstance(data, list) else [data]


@cache
def _pickle_ops(i: int) -> list[tuple[str, int, int]]:
    """(opcode name, position of its argument, argument length) of each op with an argument."""
    data = _examples()[i]["pkl"]
    ops = list(pickletools.genops(data))
    out = []
    for k, (op, _arg, pos) in enumerate(ops):
        end = ops[k + 1][2] if k + 1 < len(ops) else len(data)
        if end - pos > 1:
            out.append((op.name, pos + 1, end - pos - 1))
    return out


@cache
def _opcode_positions(i: int) -> list[int]:
    return [pos for _op, _arg, pos in pickletools.genops(_examples()[i]["pkl"])]


@contextmanager
def _tmp() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="fuzz-seed-") as name:
        yield Path(name)


@cache
def _plan_seed() -> tuple[bytes, dict[str, Any]]:
    """A plan written by write_plan (two arms, 30 samples), and its arrays and header."""
    from egoman_robot.plan.plan_file import Plan, write_plan

    rng = np.random.default_rng(3)
    m, arms, n = 30, 2, 14
    planned = rng.normal(size=(m, arms, 3))
    planned[:5] = np.nan  # no IK target during the approach
    plan = Plan(t=np.arange(m) * 0.02, q=rng.normal(size=(m, n)), qd=rng.normal(size=(m, n)), qdd=rng.normal(size=(m, n)),
                gripper=np.clip(rng.normal(0.5, 0.3, (m, arms)), 0, 1), segment=np.repeat(np.int8([0, 1, 2, 3, 4]), m // 5),
                tool_pos_planned=planned, tool_rot_planned=np.repeat(np.eye(3)[None, None], m, 0).repeat(arms, 1),
                tool_pos_achieved=rng.normal(size=(m, arms, 3)),
                tool_rot_achieved=np.repeat(np.eye(3)[None, None], m, 0).repeat(arms, 1),
                ik_position_error_m=np.abs(rng.normal(0, 0.01, (m, arms))),
                ik_rotation_error_deg=np.abs(rng.normal(0, 1, (m, arms))),
                header={"robot": "panda_bimanual", "joint_names": [f"j{i}" for i in range(n)],
                        "feasibility": {"duration_s": 0.58}, "provenance": {"sample": 1}, "task": {"name": "x", "seed": 3}})
    with _tmp() as folder:
        path = write_plan(plan, folder / "plan.npz")
        data = path.read_bytes()
    tree = {name: getattr(plan, name) for name in ("t", "q", "qd", "qdd", "gripper", "segment", "tool_pos_planned",
                                                   "tool_rot_planned", "tool_pos_achieved", "tool_rot_achieved",
                                                   "ik_position_error_m", "ik_rotation_error_deg")}
    tree["header"] = dict(plan.header, format_version=1)
    return data, tree


@cache
def _checkpoint_seed() -> tuple[bytes, dict]:
    import torch

    return CHECKPOINT.read_bytes(), torch.load(CHECKPOINT, map_location="cpu", weights_only=True)


@cache
def _journal_seed() -> dict:
    """A journal as the export writer writes it (settings, attempts from EpisodeResult.record())."""
    from egoman_robot.export.journal import JOURNAL_FORMAT
    from egoman_robot.export.settings import EpisodeResult, ExportSettings

    settings = ExportSettings(task="close-laptop", max_contact_n=20.0)
    attempts = [EpisodeResult(0, 26, False, "too forceful: 24.1 N", "close the laptop with right hand", None, 2, 0.9,
                              24.1, {"predict": 1.2, "plan": 0.4, "simulate": 3.1}).record(),
                EpisodeResult(1, 27, True, "", "close the laptop with right hand", None, 0, 0.97, 17.3,
                              {"predict": 1.1, "plan": 0.5, "simulate": 2.9, "render": 0.8}).record(),
                EpisodeResult(2, 28, False, "no plan: nothing reachable", "close the laptop with right hand").record()]
    attempts[1]["frames"] = 40  # record() counts frames it holds; the writer keeps only the count
    return {"format": JOURNAL_FORMAT, "repo_id": "egoman/close-laptop", "fps": settings.fps,
            "settings": settings.to_json(), "attempts": attempts}


def _info_seed() -> dict:
    """meta/info.json of a LeRobot v3 dataset of one kept episode (the journal's)."""
    return {"codebase_version": "v3.0", "robot_type": "panda", "total_episodes": 1, "total_frames": 40,
            "total_tasks": 1, "chunks_size": 1000, "fps": 20, "splits": {"train": "0:1"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
            "features": {"action": {"dtype": "float32", "shape": [8], "names": None},
                         "observation.state": {"dtype": "float32", "shape": [8], "names": None},
                         "observation.images.front": {"dtype": "video", "shape": [64, 64, 3],
                                                      "names": ["height", "width", "channels"]},
                         "timestamp": {"dtype": "float32", "shape": [1], "names": None},
                         "episode_index": {"dtype": "int64", "shape": [1], "names": None}}}


@cache
def _episodes_parquet() -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({"episode_index": [0], "tasks": [["close the laptop with right hand"]], "length": [40],
                      "data/chunk_index": [0], "data/file_index": [0]})
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


# ---------------------------------------------------------------- byte mutations

SPECIAL_BYTES = (0x00, 0x01, 0x7F, 0x80, 0xFF)


def mutate_bytes(data: bytes, rng: random.Random, hot: list[list[tuple[int, int]]] | None = None) -> tuple[bytes, str]:
    """One of: flip bits, set bytes to extreme values, overwrite a length-like field (`hot`:
    groups of (position, length) of fields worth hitting, e.g. per opcode its arguments; a
    group is drawn first, so that 800 floats do not drown 3 length fields), truncate, insert,
    delete or duplicate a chunk."""
    b = bytearray(data)
    ops = ["flip", "special", "truncate", "insert", "delete", "duplicate"] + (["field"] * 3 if hot else [])
    op = rng.choice(ops)
    if op == "flip":
        spots = sorted(rng.randrange(len(b)) for _ in range(rng.randint(1, 8)))
        for p in spots:
            b[p] ^= 1 << rng.randrange(8)
        return bytes(b), f"bit flips at {spots}"
    if op == "special":
        p = rng.randrange(len(b))
        b[p] = rng.choice(SPECIAL_BYTES)
        return bytes(b), f"byte {p} set to {b[p]:#04x}"
    if op == "field" and hot:
        pos, length = rng.choice(rng.choice(hot))
        length = min(length, 8)
        value = rng.choice([0, 1, 2**31 - 1, 2**31, 2**32 - 1, 2**63 - 1, 2**64 - 1, rng.getrandbits(8 * length)])
        b[pos:pos + length] = (value % (1 << (8 * length))).to_bytes(length, "little")
        return bytes(b), f"field at {pos} ({length} bytes) set to {value}"
    if op == "truncate":
        n = rng.randrange(len(b))
        return bytes(b[:n]), f"truncated to {n} bytes"
    if op == "insert":
        p, n = rng.randrange(len(b) + 1), rng.randint(1, 64)
        return bytes(b[:p] + rng.randbytes(n) + b[p:]), f"{n} random bytes inserted at {p}"
    if op == "delete":
        p = rng.randrange(len(b))
        n = rng.randint(1, 64)
        return bytes(b[:p] + b[p + n:]), f"{n} bytes deleted at {p}"
    p = rng.randrange(len(b))
    n = rng.randint(1, 256)
    return bytes(b[:p] + b[p:p + n] * rng.randint(2, 50) + b[p + n:]), f"bytes {p}..{p + n} repeated"


def mutate_text(text: str, rng: random.Random) -> tuple[bytes, str]:
    """Text-level damage of a YAML or JSON file: a number made huge or non-finite, a line
    dropped or repeated, deep nesting, non-UTF-8 bytes, or any byte mutation."""
    lines = text.splitlines(keepends=True)
    op = rng.choice(["number", "number", "drop_line", "repeat_line", "nest", "non_utf8", "bytes", "bytes"])
    if op == "number":
        import re

        numbers = list(re.finditer(r"-?\d+(\.\d+)?([eE][-+]?\d+)?", text))
        if numbers:
            m = rng.choice(numbers)
            new = rng.choice(["1e999", "-1e999", ".nan", "NaN", "Infinity", "9" * 400, "1e308", "-0", "0", "true",
                              "null", '"7"', "[1, 2]", "{a: 1}", "1e-320", "123456789012345678901234567890"])
            return (text[:m.start()] + new + text[m.end():]).encode(), f"number {m.group()} at {m.start()} -> {new}"
    if op == "drop_line" and lines:
        k = rng.randrange(len(lines))
        return "".join(lines[:k] + lines[k + 1:]).encode(), f"line {k} dropped"
    if op == "repeat_line" and lines:
        k = rng.randrange(len(lines))
        return "".join(lines[:k] + [lines[k]] * rng.randint(2, 5000) + lines[k + 1:]).encode(), f"line {k} repeated"
    if op == "nest":
        depth = rng.choice([50, 100, 1000, 10_000, 100_000])
        return ("[" * depth + text + "]" * depth).encode(), f"wrapped in {depth} lists"
    if op == "non_utf8":
        b = bytearray(text.encode())
        p = rng.randrange(len(b) + 1)
        return bytes(b[:p] + bytes([rng.choice([0x80, 0xC3, 0xFF, 0xFE])]) + b[p:]), f"non-UTF-8 byte at {p}"
    return mutate_bytes(text.encode(), rng)


# ---------------------------------------------------------------- structure mutations


def _hostile_values(rng: random.Random, for_json: bool) -> list[Any]:
    values: list[Any] = [None, True, False, "", "text", "x" * 10_000, "\x00\n", 0, -1, 7, 2**64, 10**400, 1e308,
                         -1e308, 1e-320, math.nan, math.inf, -math.inf, [], {}, [[]], [None], [1, "a"],
                         {"a": [1, 2]}, [0.0] * rng.choice([1, 5, 100, 100_000]), _deep(rng.choice([40, 70, 500]))]
    if not for_json:
        values += [np.zeros(0), np.full((3, 3), np.nan), np.array(["a", "b"]), np.arange(6).reshape(2, 3),
                   np.zeros((2, 0, 3)), np.array(1e300), np.array([1 + 2j]), (1, 2), b"bytes"]
    return values


def _deep(depth: int) -> list:
    out: list = [1.0]
    for _ in range(depth):
        out = [out]
    return out


def _children(node: Any) -> list[Any]:
    if isinstance(node, dict):
        return list(node)
    if isinstance(node, (list, tuple)):
        return list(range(len(node)))
    return []


def _mutate_array(a: np.ndarray, rng: random.Random) -> tuple[Any, str]:
    op = rng.choice(["nan", "inf", "huge", "shape", "shape", "dtype", "empty", "scalar", "list"])
    if op in ("nan", "inf", "huge") and a.size and a.dtype.kind in "fc":
        b = a.copy()
        with np.errstate(over="ignore"):  # 1e300 in a float32 array is inf: damage all the same
            b.flat[rng.randrange(b.size)] = {"nan": np.nan, "inf": -np.inf, "huge": 1e300}[op]
        return b, f"an element set to {op}"
    if op == "shape" and a.ndim:
        axis = rng.randrange(a.ndim)
        choice = rng.choice(["drop", "grow", "add_axis", "transpose"])
        if choice == "drop":
            return np.delete(a, slice(0, max(1, a.shape[axis] // 2)), axis=axis), f"axis {axis} cut"
        if choice == "grow":
            return np.concatenate([a, a], axis=axis), f"axis {axis} doubled"
        if choice == "add_axis":
            return a[None], "an axis added"
        return a.T, "transposed"
    if op == "dtype":
        target = rng.choice([np.int64, np.float32, np.bool_, np.complex128, "U8", object])
        return a.astype(target), f"dtype {np.dtype(target)}"
    if op == "empty":
        return np.zeros((0,) + a.shape[1:], a.dtype), "emptied"
    if op == "scalar":
        return a.reshape(-1)[:1].reshape(()) if a.size else np.float64(1), "a scalar"
    return a.tolist(), "as a list"


def mutate_tree(tree: Any, rng: random.Random, for_json: bool = False) -> tuple[Any, str]:
    """A copy of a nested dict/list tree (of arrays, tensors, numbers, strings) with one node
    changed: a key removed, renamed or added, or a value replaced by a wrong type, a
    non-finite or huge number, a wrongly shaped array. Containers on the path are copied; the
    rest is shared with the seed."""
    path: list[Any] = []
    node = tree
    while _children(node) and (not path or rng.random() < 0.7):
        key = rng.choice(_children(node))
        path.append(key)
        node = node[key]
    parent_path, key = path[:-1], (path[-1] if path else None)

    def rebuild(container: Any, keys: list[Any], leaf: Callable[[Any], Any]) -> Any:
        if not keys:
            return leaf(container)
        head, rest = keys[0], keys[1:]
        if isinstance(container, dict):
            return {**container, head: rebuild(container[head], rest, leaf)}
        items = list(container)
        items[head] = rebuild(items[head], rest, leaf)
        return type(container)(items) if isinstance(container, tuple) else items

    parent = tree
    for k in parent_path:
        parent = parent[k]
    if key is None:  # the root itself
        replacement = rng.choice([[tree], {"data": tree}, None, [], "text", 5])
        return replacement, f"root replaced by a {type(replacement).__name__}"
    op = rng.choice(["remove", "rename", "add", "replace", "replace", "replace", "array"])
    where = "/".join(str(k) for k in path)
    if op in ("remove", "rename", "add") and isinstance(parent, dict):
        def edit(d: dict) -> dict:
            d = dict(d)
            if op == "remove":
                d.pop(key)
            elif op == "rename":
                d[f"{key}_x" if isinstance(key, str) else str(key)] = d.pop(key)
            else:
                d["unexpected_key"] = rng.choice(_hostile_values(rng, for_json))
            return d
        return rebuild(tree, parent_path, edit), f"{op} key {where}"
    if op == "remove" and isinstance(parent, list) and parent:
        return rebuild(tree, parent_path, lambda lst: lst[:key] + lst[key + 1:]), f"list item {where} removed"
    if op == "array" and _is_tensor(node):
        return rebuild(tree, path, lambda t: _mutate_tensor(t, rng)), f"tensor {where} changed"
    if op == "array" and isinstance(node, np.ndarray):
        new, what = _mutate_array(node, rng)
        return rebuild(tree, path, lambda _: new), f"array {where}: {what}"
    if op == "array" and isinstance(node, list) and node and all(isinstance(x, (int, float)) for x in node):
        new_list = list(node)
        i = rng.randrange(len(new_list))
        new_list[i] = rng.choice([math.nan, math.inf, 1e300, 10**30, "1", None, True])
        return rebuild(tree, path, lambda _: new_list), f"number list {where}: item {i} -> {new_list[i]!r}"
    value = rng.choice(_hostile_values(rng, for_json))
    return rebuild(tree, path, lambda _: value), f"{where} -> {type(value).__name__} {str(value)[:40]}"


def _is_tensor(x: Any) -> bool:
    return type(x).__module__.startswith("torch") and hasattr(x, "shape")


def _mutate_tensor(t: Any, rng: random.Random) -> Any:
    import torch

    op = rng.choice(["nan", "shape", "dtype", "empty", "huge"])
    if op == "nan" and t.is_floating_point() and t.numel():
        t = t.clone()
        t.view(-1)[rng.randrange(t.numel())] = math.nan
        return t
    if op == "shape" and t.dim():
        return torch.cat([t, t], dim=rng.randrange(t.dim()))
    if op == "dtype":
        return t.to(rng.choice([torch.int64, torch.float64, torch.bool, torch.complex64]))
    if op == "huge":
        return torch.zeros(rng.choice([(1,), (0,), (3, 3)]))
    return t.reshape(-1)[:0]


def _to_json(tree: Any) -> Any:
    """numpy values as lists (what a JSON file could hold)."""
    if isinstance(tree, dict):
        return {str(k): _to_json(v) for k, v in tree.items()}
    if isinstance(tree, (list, tuple)):
        return [_to_json(v) for v in tree]
    if isinstance(tree, (np.ndarray, np.generic)):
        return tree.tolist()
    if isinstance(tree, bytes):
        return tree.decode("latin1")
    return tree


def _dump_json(tree: Any) -> bytes:
    try:
        return json.dumps(_to_json(tree)).encode()
    except (ValueError, RecursionError):  # 10**400 is fine; only pathological trees fail
        return b"[]"


def _dump_yaml(tree: Any) -> bytes:
    import yaml

    try:
        return yaml.safe_dump(_to_json(tree), sort_keys=False).encode()
    except (yaml.YAMLError, RecursionError):
        return b"{}"


# ---------------------------------------------------------------- generators, one per reader


def _example(rng: random.Random) -> tuple[int, dict[str, bytes]]:
    i = rng.randrange(len(_examples()))
    return i, _examples()[i]


def _prediction_files(ex: dict[str, bytes], pkl: bytes) -> dict[str, bytes]:
    """The result pickle under its own name (its records name the image) and its real siblings."""
    stem = ex["stem"].decode()
    return {f"{stem}_result.pkl": pkl, f"{stem}+cam_intri.json": ex["json"], f"{stem}+past_motion.npy": ex["npy"]}


def gen_prediction_bytes(rng: random.Random) -> Case:
    i, ex = _example(rng)
    groups: dict[str, list[tuple[int, int]]] = {}
    for name, pos, length in _pickle_ops(i):
        groups.setdefault(name, []).append((pos, length))
    hot = list(groups.values())  # FRAME, BINBYTES, BINUNICODE, BININT, BINPUT, BINGET, BINFLOAT, ...
    if rng.random() < 0.2:  # an opcode turned into another: LONG_BINPUT's index then comes from the next bytes
        pos = rng.choice(_opcode_positions(i))
        code = rng.choice(pickletools.opcodes).code.encode("latin1")
        data, kind = ex["pkl"][:pos] + code + ex["pkl"][pos + 1:], f"opcode at {pos} -> {code!r}"
    else:
        data, kind = mutate_bytes(ex["pkl"], rng, hot)
    return Case("prediction_bytes", f"example {i}: {kind}", _prediction_files(ex, data))


def gen_prediction_structure(rng: random.Random) -> Case:
    i, ex = _example(rng)
    tree, kind = mutate_tree(_records(i), rng)
    protocol = rng.choice([2, 4, 5])
    try:
        data = pickle.dumps(tree, protocol=protocol)
    except (pickle.PicklingError, RecursionError, TypeError, ValueError):
        data = pickle.dumps([], protocol=protocol)
    return Case("prediction_structure", f"example {i}: {kind} (protocol {protocol})", _prediction_files(ex, data))


def gen_past_motion(rng: random.Random) -> Case:
    i, ex = _example(rng)
    if rng.random() < 0.5:
        data, kind = mutate_bytes(ex["npy"], rng, [[(8, 2)], [(10, 118)]])  # the header length and header
    else:
        array = np.load(io.BytesIO(ex["npy"]), allow_pickle=False)
        new, kind = _mutate_array(array, rng)
        sink = io.BytesIO()
        np.save(sink, np.asarray(new), allow_pickle=True)  # object arrays too: the reader must refuse them
        data = sink.getvalue()
    return Case("past_motion", f"example {i}: {kind}", {"m+past_motion.npy": data})


def gen_intrinsics(rng: random.Random) -> Case:
    i, ex = _example(rng)
    if rng.random() < 0.5:
        data, kind = mutate_text(ex["json"].decode(), rng)
    else:
        tree, kind = mutate_tree(json.loads(ex["json"]), rng, for_json=True)
        data = _dump_json(tree)
    return Case("intrinsics", f"example {i}: {kind}", {"c+cam_intri.json": data})


def _yaml_case(reader: str, name: str, seed_text: str, rng: random.Random, file_name: str) -> Case:
    import yaml

    op = rng.random()
    if op < 0.45:
        data, kind = mutate_text(seed_text, rng)
    elif op < 0.9:
        tree, kind = mutate_tree(yaml.safe_load(seed_text), rng, for_json=True)
        data = _dump_yaml(tree)
    else:  # aliases: a few kB that stand for billions of values
        data = (seed_text + "\nbomb_a: &a [x, x, x, x, x, x, x, x, x, x]\n"
                + "".join(f"bomb_{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))).encode()
        kind = "alias bomb (10^9 values)"
    return Case(reader, f"{name}: {kind}", {file_name: data})


def gen_calibration(rng: random.Random) -> Case:
    from egoman_robot.retarget.calibration import CALIBRATION_DIR

    seeds = {"head_standing": _text(CALIBRATION_DIR / "head_standing.yaml"),
             "matrix_raw": "name: mine\ncamera_frame: raw\nT_base_cam:\n  position: [0.1, 0.2, 0.9]\n"
                           "  rotation: [[0, -0.643, 0.766], [-1, 0, 0], [0, -0.766, -0.643]]\n"}
    name = rng.choice(sorted(seeds))
    return _yaml_case("calibration", name, seeds[name], rng, "calib.yaml")


def gen_robot(rng: random.Random) -> Case:
    from egoman_robot.robots.registry import ROBOTS_DIR

    name = rng.choice(ROBOTS)
    return _yaml_case("robot", name, _text(ROBOTS_DIR / f"{name}.yaml"), rng, "robot.yaml")


def gen_plan(rng: random.Random) -> Case:
    data, tree = _plan_seed()
    if rng.random() < 0.4:
        new, kind = mutate_bytes(data, rng)
        return Case("plan", kind, {"plan.npz": new})
    mutated, kind = mutate_tree(tree, rng)
    if not isinstance(mutated, dict):
        mutated, kind = {"header": mutated}, kind + " (as the header)"
    arrays = {k: v for k, v in mutated.items() if k != "header"}
    header = mutated.get("header", {})
    sink = io.BytesIO()
    try:
        header_array = np.array(json.dumps(_to_json(header))) if rng.random() < 0.9 else np.asarray(header)
        np.savez_compressed(sink, header=header_array, **{k: np.asarray(v) for k, v in arrays.items()})
    except (ValueError, TypeError, RecursionError):
        sink = io.BytesIO()
        np.savez_compressed(sink, header=np.array("[]"))
    return Case("plan", kind, {"plan.npz": sink.getvalue()})


def gen_checkpoint(rng: random.Random) -> Case:
    import torch

    data, tree = _checkpoint_seed()
    if rng.random() < 0.25:
        new, kind = mutate_bytes(data, rng)
        return Case("checkpoint", kind, {"predictor.pt": new})
    mutated, kind = mutate_tree(tree, rng)
    sink = io.BytesIO()
    try:
        torch.save(mutated, sink)
    except Exception:  # torch.save refuses few things; any of them: an empty checkpoint instead
        sink = io.BytesIO()
        torch.save({}, sink)
        kind += " (unsaveable: saved {})"
    return Case("checkpoint", kind, {"predictor.pt": sink.getvalue()})


def gen_journal(rng: random.Random) -> Case:
    from egoman_robot.export.journal import JOURNAL

    seed = _journal_seed()
    if rng.random() < 0.4:
        data, kind = mutate_text(json.dumps(seed, indent=1), rng)
    else:
        tree, kind = mutate_tree(seed, rng, for_json=True)
        data = _dump_json(tree)
    return Case("journal", kind, {str(JOURNAL): data})


def gen_info(rng: random.Random) -> Case:
    from egoman_robot.export.info import INFO
    from egoman_robot.export.journal import JOURNAL

    seed = _info_seed()
    if rng.random() < 0.4:
        data, kind = mutate_text(json.dumps(seed, indent=4), rng)
    else:
        tree, kind = mutate_tree(seed, rng, for_json=True)
        data = _dump_json(tree)
    return Case("info", kind, {str(INFO): data, "meta/episodes/chunk-000/file-000.parquet": _episodes_parquet(),
                               str(JOURNAL): json.dumps(_journal_seed()).encode()})


def _png(width: int, height: int) -> bytes:
    """A 1x1 PNG whose header claims width x height (its CRC fixed): the size is read, never decoded."""
    from PIL import Image

    sink = io.BytesIO()
    Image.new("RGB", (1, 1)).save(sink, format="PNG")
    b = bytearray(sink.getvalue())
    b[16:24] = width.to_bytes(4, "big") + height.to_bytes(4, "big")
    b[29:33] = zlib.crc32(bytes(b[12:29])).to_bytes(4, "big")
    return bytes(b)


def gen_image(rng: random.Random) -> Case:
    i, ex = _example(rng)
    if rng.random() < 0.2:
        w, h = rng.choice([(12_000, 12_000), (100_000, 100_000), (2**31 - 1, 1), (7072, 7072), (1, 1)])
        return Case("image", f"a PNG header claiming {w} x {h}", {"image.png": _png(w, h)})
    data, kind = mutate_bytes(ex["jpg"], rng, [[(2, 200)]])
    return Case("image", f"example {i} JPEG: {kind}", {"image.jpg": data})


# ---------------------------------------------------------------- the readers


def _read_prediction(folder: Path) -> object:
    from egoman_robot.egoman.readers import read_predictions

    return read_predictions(next(folder.glob("*_result.pkl")))


def _read_past_motion(folder: Path) -> object:
    from egoman_robot.egoman.readers import read_past_motion

    return read_past_motion(folder / "m+past_motion.npy")


def _read_intrinsics(folder: Path) -> object:
    from egoman_robot.egoman.camera import read_intrinsics

    return read_intrinsics(folder / "c+cam_intri.json")


def _read_calibration(folder: Path) -> object:
    from egoman_robot.retarget.calibration import load_calibration

    return load_calibration(folder / "calib.yaml")


def _read_robot(folder: Path) -> object:
    from egoman_robot.robots.registry import load_robot

    return load_robot(folder / "robot.yaml")


def _read_plan(folder: Path) -> object:
    from egoman_robot.plan.plan_file import read_plan

    return read_plan(folder / "plan.npz")


def _read_checkpoint(folder: Path) -> object:
    from egoman_robot.predictor.checkpoint import load_predictor

    return load_predictor(folder / "predictor.pt")


def _read_journal(folder: Path) -> object:
    from egoman_robot.export.info import summarize_journal
    from egoman_robot.export.journal import read_journal

    return summarize_journal(read_journal(folder))  # what dataset-info makes of it


def _read_info(folder: Path) -> object:
    from egoman_robot.export.info import summarize

    return summarize(folder).lines()  # dataset-info's summary, printed


def _read_image(folder: Path) -> object:
    from egoman_robot.file_limits import read_rgb

    return read_rgb(next(folder.glob("image.*")))


@dataclass(frozen=True)
class Reader:
    generate: Callable[[random.Random], Case]
    read: Callable[[Path], object]
    time_bound_s: float = 2.0  # a refusal or a read must finish within this
    traced: bool = True  # measure with tracemalloc (torch's allocations are not traced: RSS only)


READERS: dict[str, Reader] = {
    "prediction_bytes": Reader(gen_prediction_bytes, _read_prediction),
    "prediction_structure": Reader(gen_prediction_structure, _read_prediction),
    "past_motion": Reader(gen_past_motion, _read_past_motion),
    "intrinsics": Reader(gen_intrinsics, _read_intrinsics),
    "calibration": Reader(gen_calibration, _read_calibration),
    "robot": Reader(gen_robot, _read_robot),
    "plan": Reader(gen_plan, _read_plan),
    # An accepted checkpoint builds the model (within its element budget): ~0.4 s here.
    "checkpoint": Reader(gen_checkpoint, _read_checkpoint, time_bound_s=6.0, traced=False),
    "journal": Reader(gen_journal, _read_journal),
    "info": Reader(gen_info, _read_info),
    "image": Reader(gen_image, _read_image),
}


def make_case(reader: str, rng: random.Random) -> Case:
    return READERS[reader].generate(rng)


def _max_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux


def run_case(case: Case, folder: Path, trace: bool | None = None) -> Outcome:
    """Write the case into `folder` (empty) and read it with its reader: timed, with its memory
    measured (tracemalloc's peak if `trace`, default the reader's; the growth of peak RSS always)."""
    from egoman_robot.errors import EgomanError

    reader = READERS[case.reader]
    trace = reader.traced if trace is None else trace
    case.write(folder)
    rss_before = _max_rss_bytes()
    if trace:
        tracemalloc.start()
    start = time.perf_counter()
    status, message, tb = "ok", "", ""
    try:
        reader.read(folder)
    except EgomanError as e:
        status, message = "refused", str(e)
    except Exception as e:  # noqa: BLE001 (a crash is what we are looking for)
        status, message, tb = "crash", f"{type(e).__name__}: {e}", traceback.format_exc()
    seconds = time.perf_counter() - start
    peak = 0
    if trace:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return Outcome(status, seconds, message, peak, max(0, _max_rss_bytes() - rss_before), tb)


@dataclass
class Tally:
    """What fuzz_readers.py reports per reader."""

    cases: int = 0
    ok: int = 0
    refused: int = 0
    crashes: list[str] = field(default_factory=list)
    slowest_refusal: tuple[float, str] = (0.0, "")
    slowest_read: tuple[float, str] = (0.0, "")
    max_traced: tuple[int, str] = (0, "")
    max_rss_growth: tuple[int, str] = (0, "")

    def add(self, case_kind: str, outcome: Outcome) -> None:
        self.cases += 1
        if outcome.status == "ok":
            self.ok += 1
            self.slowest_read = max(self.slowest_read, (outcome.seconds, case_kind))
        elif outcome.status == "refused":
            self.refused += 1
            self.slowest_refusal = max(self.slowest_refusal, (outcome.seconds, case_kind))
        else:
            self.crashes.append(f"{case_kind}: {outcome.message[:200]}")
        self.max_traced = max(self.max_traced, (outcome.traced_peak_bytes, case_kind))
        self.max_rss_growth = max(self.max_rss_growth, (outcome.rss_growth_bytes, case_kind))


def seed_for(seed: int, index: int) -> int:
    """The seed of case `index` of a run seeded `seed` (stable across Python versions)."""
    return zlib.crc32(f"{seed}:{index}".encode())



def warm_up(readers: list[str] | None = None) -> None:
    """Import the readers' modules and read each unmutated seed once (all readers by default),
    so that no case's time includes an import (scipy's alone takes a second or two)."""
    for name in readers or READERS:
        with _tmp() as folder:
            READERS[name].read(_seed_case(name).write(folder))


def _seed_case(reader: str) -> Case:
    """The unmutated seed files of a reader (they must be read without complaint)."""
    ex = _examples()[0]
    from egoman_robot.export.info import INFO
    from egoman_robot.export.journal import JOURNAL
    from egoman_robot.retarget.calibration import CALIBRATION_DIR
    from egoman_robot.robots.registry import ROBOTS_DIR

    files = {
        "prediction_bytes": _prediction_files(ex, ex["pkl"]),
        "prediction_structure": _prediction_files(ex, ex["pkl"]),
        "past_motion": {"m+past_motion.npy": ex["npy"]},
        "intrinsics": {"c+cam_intri.json": ex["json"]},
        "calibration": {"calib.yaml": (CALIBRATION_DIR / "head_standing.yaml").read_bytes()},
        "robot": {"robot.yaml": (ROBOTS_DIR / "panda_bimanual.yaml").read_bytes()},
        "plan": {"plan.npz": _plan_seed()[0]},
        "checkpoint": {"predictor.pt": _checkpoint_seed()[0]},
        "journal": {str(JOURNAL): json.dumps(_journal_seed()).encode()},
        "info": {str(INFO): json.dumps(_info_seed()).encode(),
                 "meta/episodes/chunk-000/file-000.parquet": _episodes_parquet(),
                 str(JOURNAL): json.dumps(_journal_seed()).encode()},
        "image": {"image.jpg": ex["jpg"]},
    }[reader]
    return Case(reader, "unmutated seed", files)
