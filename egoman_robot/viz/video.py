"""MP4 videos of rollouts (imageio's bundled ffmpeg; no system ffmpeg needed)."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np


def write_video(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """frames (F, H, W, 3) uint8 -> H.264 mp4, written to a temporary name and renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                ffmpeg_log_level="error") as writer:
            for frame in frames:
                writer.append_data(frame)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
