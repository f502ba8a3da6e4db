"""What a recorded camera frame costs: rendering it, and writing it through lerobot's writer.

    python sim_eval/benchmarks/bench_writer.py [--task open-cabinet] [--frames 240] [--size 128]
        [--out sim_eval/results/bench_writer.json]

Renders `--frames` frames of each of the task's three cameras while the scene stands still
(milliseconds of CPU per frame, default robot meshes and with the collision meshes), then writes
them as one episode through lerobot's LeRobotDataset with streaming encoding (what the export
uses) and with its PNG path, and times the pieces of the streaming encoder on their own:
SVT-AV1 at lerobot's GOP of 2 frames, the same at the encoder's default GOP, and the running
quantile statistics it computes for every frame. CPU seconds per camera frame (process time, all
threads), so the figures add up to what a core spends.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np

from egoman_robot.atomic_write import atomic_path


def render_frames(task: str, frames: int, size: int, meshes: str) -> tuple[dict[str, list[np.ndarray]], float]:
    """Images per camera, and the CPU ms per frame it took."""
    from egoman_robot.sim.registry import make_task
    from egoman_robot.sim.render import RenderOptions

    sim = make_task(task, seed=0, render_options=RenderOptions(robot_meshes=meshes))
    cameras = tuple(sim.camera_names)
    for camera in cameras:
        sim.render(camera, size, size)  # the GL context and the scene's first upload
    start = time.process_time()
    images = {camera: [sim.render(camera, size, size) for _ in range(frames)] for camera in cameras}
    ms = 1e3 * (time.process_time() - start) / (frames * len(cameras))
    sim.close()
    return images, ms


def lerobot_write_ms(images: dict[str, list[np.ndarray]], streaming: bool) -> float:
    """CPU ms per camera frame to write one episode through LeRobotDataset."""
    import datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    datasets.disable_progress_bars()
    os.environ.setdefault("SVT_LOG", "1")
    size = next(iter(images.values()))[0].shape
    features = {"observation.state": {"dtype": "float32", "shape": (8,), "names": None}}
    for camera in images:
        features[f"observation.images.{camera}"] = {"dtype": "video", "shape": size,
                                                    "names": ["height", "width", "channels"]}
    root = Path(tempfile.mkdtemp()) / "ds"
    options = {"streaming_encoding": True, "encoder_queue_maxsize": 10**6} if streaming else {}
    try:
        dataset = LeRobotDataset.create("bench/writer", fps=20, features=features, root=root, use_videos=True, **options)
        frames = len(next(iter(images.values())))
        start = time.process_time()
        for j in range(frames):
            frame = {"observation.state": np.zeros(8, np.float32), "task": "bench"}
            frame.update({f"observation.images.{c}": images[c][j] for c in images})
            dataset.add_frame(frame)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dataset.save_episode(parallel_encoding=False)
        dataset.finalize()
        return 1e3 * (time.process_time() - start) / (frames * len(images))
    finally:
        shutil.rmtree(root.parent, ignore_errors=True)


def encoder_pieces_ms(images: list[np.ndarray]) -> dict[str, float]:
    """CPU ms per frame of SVT-AV1 at GOP 2 and at its default GOP, and of the running stats."""
    import av
    from lerobot.datasets.compute_stats import RunningQuantileStats, auto_downsample_height_width
    from lerobot.datasets.video_utils import _get_codec_options
    from PIL import Image

    def encode(gop: int | None) -> float:
        path = Path(tempfile.mkdtemp()) / "v.mp4"
        start = time.process_time()
        container = av.open(str(path), "w")
        stream = container.add_stream("libsvtav1", 20, options=_get_codec_options("libsvtav1", gop, 30, None))
        stream.pix_fmt, stream.height, stream.width = "yuv420p", images[0].shape[0], images[0].shape[1]
        stream.time_base = Fraction(1, 20)
        for i, image in enumerate(images):
            frame = av.VideoFrame.from_image(Image.fromarray(image))
            frame.pts, frame.time_base = i, Fraction(1, 20)
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
        container.close()
        shutil.rmtree(path.parent, ignore_errors=True)
        return 1e3 * (time.process_time() - start) / len(images)

    stats = RunningQuantileStats()
    start = time.process_time()
    for image in images:
        small = auto_downsample_height_width(image.transpose(2, 0, 1))
        stats.update(small.transpose(1, 2, 0).reshape(-1, small.shape[0]))
    stats_ms = 1e3 * (time.process_time() - start) / len(images)
    return {"svtav1_gop2": encode(2), "svtav1_default_gop": encode(None), "running_stats": stats_ms}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="open-cabinet")
    p.add_argument("--frames", type=int, default=240)
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--out", type=Path, default=Path("sim_eval/results/bench_writer.json"))
    args = p.parse_args()
    if args.frames < 2 or args.size < 8:
        p.error("--frames must be at least 2 and --size at least 8")
    os.environ.setdefault("SVT_LOG", "1")
    images, render_ms = render_frames(args.task, args.frames, args.size, "simplified")
    _, collision_ms = render_frames(args.task, args.frames, args.size, "collision")
    figures = {"render_simplified": render_ms, "render_collision": collision_ms,
               "lerobot_streaming": lerobot_write_ms(images, streaming=True),
               "lerobot_png": lerobot_write_ms(images, streaming=False),
               **encoder_pieces_ms(images[next(iter(images))])}
    cameras = len(images)
    print(f"{args.task}, {cameras} cameras at {args.size}x{args.size}, {args.frames} frames each; "
          "CPU ms per camera frame:")
    for name, ms in figures.items():
        print(f"  {name:22s} {ms:6.2f}")
    per_episode = (figures["render_simplified"] + figures["lerobot_streaming"]) * cameras * args.frames / 1e3
    print(f"rendering and writing an episode of {args.frames} frames: {per_episode:.1f} s of CPU, "
          f"a ceiling of {3600 / per_episode:.0f} episodes per hour per core before anything else")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as tmp:
        tmp.write_text(json.dumps({"task": args.task, "cameras": cameras, "frames": args.frames, "size": args.size,
                                   "cpu_ms_per_camera_frame": figures, "episode_cpu_s": per_episode}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
