"""Output paths checked before any work is done, and a run's files made visible together.

`check_paths` refuses, in one line, an output that cannot be written (a folder where a file goes
or the reverse, a parent that is a file, an unwritable or missing filesystem), two outputs that
are the same path, and an output that is also one of the run's inputs. Missing folders on the way
are fine: the writers make them. `StagedOutputs` writes each file of a run to a temporary name
beside it and renames them all into place only when the run has succeeded.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from egoman_robot.atomic_write import settle
from egoman_robot.errors import EgomanError

PathKind = Literal["file", "folder"]


def _nearest_existing(path: Path) -> Path:
    """`path` itself or its nearest ancestor that exists (lexically: '..' is not followed)."""
    current = path
    while not os.path.lexists(current) and current != current.parent:
        current = current.parent
    return current


def _probe(folder: Path) -> str | None:
    """Why a file cannot be made in `folder` (tried for real: permissions, read-only filesystems)."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".egoman-probe-")
    except OSError as exc:
        return f"cannot be written: {folder} is not writable ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(name)
    return None


def output_problem(path: str | Path, kind: PathKind) -> str | None:
    """Why `path` cannot be written as a `kind` ("file" or "folder"), or None if it can."""
    path = Path(path)
    if os.path.lexists(path):
        if kind == "file" and path.is_dir():
            return "is a folder, not a file"
        if kind == "folder" and not path.is_dir():
            return "is a file, not a folder"
        if kind == "file" and not os.access(path, os.W_OK):
            return "is read-only"
    if kind == "folder" and path.is_dir():
        return _probe(path)
    anchor = _nearest_existing(path.parent)
    if not anchor.is_dir():
        return f"cannot be made: {anchor} is a file, not a folder"
    return _probe(anchor)


def _same(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def check_paths(outputs: Mapping[str, tuple[Path, PathKind]], inputs: Mapping[str, Path | None] = {}) -> None:
    """Refuse the run's outputs (label -> (path, kind)) that cannot be written, coincide with each
    other, or coincide with an input (label -> path; None: not given). Labels are the caller's
    words for the paths (the CLI's flags); nothing is created or changed."""
    for label, (path, kind) in outputs.items():
        problem = output_problem(path, kind)
        if problem:
            raise EgomanError(f"{label} {path} {problem}")
    items = list(outputs.items())
    for i, (label, (path, _)) in enumerate(items):
        for other, (other_path, _) in items[i + 1:]:
            if _same(path, other_path):
                raise EgomanError(f"{label} and {other} are the same path {path}: one would overwrite the other")
        for name, source in inputs.items():
            if source is not None and _same(path, Path(source)):
                raise EgomanError(f"{label} {path} is also {name}: writing it would destroy the input")


class StagedOutputs:
    """`with StagedOutputs() as out: write(out.path(final)); ...; out.commit()`: every file is
    written under a temporary name beside its final one (same suffix: writers that pick the
    format by the name still work); `commit` syncs and renames them all into place. Leaving the
    block without committing (an error, Ctrl-C) removes them and leaves what was there before."""

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []

    def path(self, final: str | Path) -> Path:
        final = Path(final)
        final.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=final.parent, prefix=f".{final.stem}.", suffix=f".partial{final.suffix}")
        os.close(fd)
        self._staged.append((Path(name), final))
        return Path(name)

    @property
    def finals(self) -> list[Path]:
        return [final for _, final in self._staged]

    def commit(self) -> list[Path]:
        for tmp, _ in self._staged:
            settle(tmp)
        for tmp, final in self._staged:
            os.replace(tmp, final)
        finals = self.finals
        self._staged = []
        return finals

    def discard(self) -> None:
        for tmp, _ in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged = []

    def __enter__(self) -> StagedOutputs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()
