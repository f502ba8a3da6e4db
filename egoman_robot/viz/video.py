"""MP4 videos of rollouts (imageio's bundled ffmpeg; no system ffmpeg needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np

from egoman_robot.atomic_write import atomic_path


def write_video(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """frames (F, H, W, 3) uint8 -> H.264 mp4, written whole or not at all (atomic_path)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        writer: Any = imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                         ffmpeg_log_level="error")  # the ffmpeg plugin's writer
        with writer:
            for frame in frames:
                writer.append_data(frame)
    return path
