"""MP4 videos of rollouts (imageio's bundled ffmpeg; no system ffmpeg needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np

from egoman_robot.atomic_write import atomic_path

# x264's speed preset: "veryfast" writes a 355-frame 360x480 rollout video in 0.6x the time of
# the default "medium", 4% larger (1.18 s against 1.90 s, 747 against 721 kB, measured here).
X264_PRESET = "veryfast"


def write_video(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """frames (F, H, W, 3) uint8 -> H.264 mp4, written whole or not at all (atomic_path)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        writer: Any = imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                         ffmpeg_log_level="error",  # the ffmpeg plugin's writer
                                         output_params=["-preset", X264_PRESET])
        with writer:
            for frame in frames:
                writer.append_data(frame)
    return path
