"""Files written whole or not at all: a temporary file beside the target, renamed into place.

Readers never see half a file, and a failed write leaves what was there before.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO


def fsync_path(path: str | Path) -> None:
    """Flush a file or a folder (its entries: renames, new files) to the disk."""
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if os.path.isdir(path) else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def settle(tmp: str | Path) -> None:
    """A temporary file made ready to be renamed into place: on the disk, with the user's usual
    permissions (mkstemp alone makes 0600)."""
    fsync_path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """`with atomic_path(path) as tmp: writer(tmp)`: a temporary path beside `path` with the same
    suffix (for writers that choose the format by the name, e.g. a video), synced to disk and
    renamed into place when the block succeeds, removed when it fails. It ends up with the
    user's usual file permissions (mkstemp alone makes 0600). The folder must exist."""
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        settle(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_write(path: str | Path) -> Iterator[BinaryIO]:
    """`with atomic_write(path) as fh: ...` writes binary data to `path` atomically (atomic_path)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        yield fh
