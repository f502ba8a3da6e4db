"""Export throughput: successful episodes per hour per core, three cameras at 128x128.

Runs the export on one task for a few configurations, each into a fresh dataset, and prints per
configuration the rate, the share of the time in prediction, planning, simulation, rendering and
encoding (summed over the workers; encoding and commits run in the driver), and the ceiling each
stage alone would allow (3600 s over its seconds per successful episode). Baselines in the same
run: the configuration before issue 15 (robosuite's detailed robot meshes, 150 flow steps), so
the speed-up is a ratio on whatever load the machine has; the same export in one process
without Ray when --workers > 0; MimicGen's reported ~100 successful demos per hour per process.
Saves the robot drawn with each kind of mesh side by side (--image) and the figures as JSON.

    python sim_eval/benchmarks/bench_export.py [--task open-cabinet] [--episodes 8] [--workers 0]
        [--only TEXT] [--out sim_eval/results/bench_export.json] [--image sim_eval/results/robot_meshes.png]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from egoman_robot.atomic_write import atomic_path, atomic_write
from egoman_robot.export.runner import export
from egoman_robot.export.settings import ExportSettings, RunConfig
from egoman_robot.sim.interface import ROBOT_MESHES

MIMICGEN_PER_HOUR_PER_PROCESS = 100.0
GOAL_PER_HOUR_PER_CORE = 1000.0
STAGES = ("predict", "plan", "simulate", "render", "encode", "commit")
RESULTS = Path(__file__).resolve().parents[1] / "results"


def configurations(task: str) -> dict[str, ExportSettings]:
    default = ExportSettings(task=task)
    return {
        "default": default,
        "before issue 15: visual meshes, 150 flow steps": replace(default, robot_meshes="visual", flow_steps=150),
        "collision meshes": replace(default, robot_meshes="collision"),
        "scripted demonstrations (no prediction)": replace(default, source="scripted"),
    }


def save_mesh_comparison(task: str, path: Path) -> None:
    """The front camera at 128x128 and 360x480 with each kind of robot mesh, left to right."""
    from PIL import Image

    from egoman_robot.sim.registry import make_task
    from egoman_robot.sim.render import RenderOptions

    rows = []
    for height, width in ((128, 128), (360, 480)):
        row = []
        for meshes in ROBOT_MESHES:
            sim = make_task(task, seed=0, render_options=RenderOptions(robot_meshes=meshes))
            image = Image.fromarray(sim.render("front", width, height)).resize((480, 360), Image.NEAREST)
            row.append(np.asarray(image))
        rows.append(np.concatenate(row, axis=1))
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        Image.fromarray(np.concatenate(rows, axis=0)).save(tmp, format="PNG")
    print(f"robot meshes {', '.join(ROBOT_MESHES)} (left to right; 128x128 above, 360x480 below): {path}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="open-cabinet")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--workers", type=int, default=0, help="Ray workers (0: in this process, the per-core rate)")
    p.add_argument("--only", help="run only the configurations whose name contains this text")
    p.add_argument("--out", type=Path, default=RESULTS / "bench_export.json")
    p.add_argument("--image", type=Path, default=RESULTS / "robot_meshes.png")
    args = p.parse_args()
    torch.set_num_threads(1)
    save_mesh_comparison(args.task, args.image)
    root = Path(tempfile.mkdtemp(prefix="bench_export_"))
    runs = [(name, settings, args.workers) for name, settings in configurations(args.task).items()]
    if args.workers:
        runs.append(("default, one process without Ray", configurations(args.task)["default"], 0))
    rows = []
    try:
        for i, (name, settings, workers) in enumerate(runs):
            if args.only and args.only not in name:
                continue
            print(f"\n== {name} (workers {workers or 'none: in this process'})", flush=True)
            report = export(settings, RunConfig(episodes=args.episodes, workers=workers), root / f"run{i}", progress=True)
            for line in report.lines():
                print(line)
            busy = sum(report.stage_s.values()) or 1.0
            per_episode = {k: v / max(report.new_episodes, 1) for k, v in report.stage_s.items()}
            rows.append({"configuration": name, "workers": workers, "episodes": report.new_episodes,
                         "attempts": report.attempts, "wall_s": round(report.wall_s, 2),
                         "per_hour_per_core": round(report.per_hour_per_core, 1),
                         "share": {k: round(v / busy, 4) for k, v in report.stage_s.items()},
                         "stage_s_per_episode": {k: round(v, 4) for k, v in per_episode.items()},
                         "settings": settings.to_json()})
    finally:
        shutil.rmtree(root, ignore_errors=True)

    print(f"\nExport throughput on {args.task}, {args.episodes} successful episodes per configuration, "
          f"cameras ego+front+wrist at 128x128, {os.cpu_count()} cores here (goal {GOAL_PER_HOUR_PER_CORE:.0f}/h/core)")
    print(f"{'configuration':48s} {'workers':>7s} {'ok/att':>7s} {'wall s':>7s} {'/h/core':>8s} {'x MimicGen':>10s}  "
          + " ".join(f"{s:>8s}" for s in STAGES))
    for row in rows:
        rate = row["per_hour_per_core"]
        print(f"{row['configuration']:48s} {row['workers']:>7d} {row['episodes']:>3d}/{row['attempts']:<3d} "
              f"{row['wall_s']:>7.1f} {rate:>8.0f} {rate / MIMICGEN_PER_HOUR_PER_PROCESS:>10.1f}  "
              + " ".join(f"{100 * row['share'].get(s, 0):>7.0f}%" for s in STAGES))
    print("\nCeiling of each stage alone (successful episodes per hour per core if nothing else took time):")
    for row in rows:
        ceilings = {s: 3600.0 / v for s, v in row["stage_s_per_episode"].items() if v > 0}
        row["ceiling_per_hour"] = {s: round(c) for s, c in ceilings.items()}
        print(f"  {row['configuration']:46s} " + " ".join(f"{s} {ceilings[s]:.0f}" for s in STAGES if s in ceilings))
    by_name = {r["configuration"]: r for r in rows}
    ratios = {}
    default, before = by_name.get("default"), by_name.get("before issue 15: visual meshes, 150 flow steps")
    if default and before:
        ratios["default_vs_before"] = round(default["per_hour_per_core"] / max(before["per_hour_per_core"], 1e-9), 2)
        print(f"\ndefault vs before issue 15, same run: {ratios['default_vs_before']:.2f}x the episodes per hour per core")
    inline = by_name.get("default, one process without Ray")
    if default and inline and default["workers"]:
        ratios["ray_vs_one_process"] = round((default["episodes"] / default["wall_s"])
                                             / (inline["episodes"] / inline["wall_s"]), 2)
        print(f"Ray with {default['workers']} workers vs one process: "
              f"{ratios['ray_vs_one_process']:.2f}x the episodes per second")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out) as fh:
        fh.write((json.dumps({"task": args.task, "episodes": args.episodes, "cores": os.cpu_count(),
                              "goal_per_hour_per_core": GOAL_PER_HOUR_PER_CORE, "rows": rows, "ratios": ratios,
                              "image": str(args.image)}, indent=1) + "\n").encode())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
