"""Export throughput: successful episodes per hour per core, three cameras at 128x128.

Runs `egoman-robot export` on one task for a few configurations, each into a fresh dataset,
and prints per configuration the rate and the share of the time in prediction, planning,
simulation, rendering and encoding (stage times are summed over the workers; encoding and
commits run in the driver process). Baselines in the same run: the same export in one
process without Ray (the scaling ratio) and MimicGen's reported ~100 successful demos per
hour per process (the issue's yardstick; the goal is ten times that).

    python sim_eval/benchmarks/bench_export.py [--task open-cabinet] [--episodes 8] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import torch

from egoman_robot.export.runner import export
from egoman_robot.export.settings import ExportSettings, RunConfig

MIMICGEN_PER_HOUR_PER_PROCESS = 100.0


def configurations(task: str) -> dict[str, ExportSettings]:
    default = ExportSettings(task=task)  # K=10, 150 flow steps, detailed robot meshes, first clean sample
    fast = replace(default, flow_steps=50, robot_meshes="collision")
    return {
        "default": default,
        "default, best of K (plan all)": replace(default, selection="best"),
        "fast: 50 flow steps, collision meshes": fast,
        "fast, scripted demonstrations": replace(fast, source="scripted"),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="open-cabinet")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--only", help="run only the configurations whose name contains this text")
    args = p.parse_args()
    torch.set_num_threads(1)
    root = Path(tempfile.mkdtemp(prefix="bench_export_"))
    rows = []
    runs = [(name, settings, args.workers) for name, settings in configurations(args.task).items()]
    runs.append(("fast, one process without Ray", configurations(args.task)["fast: 50 flow steps, collision meshes"], 0))
    try:
        for i, (name, settings, workers) in enumerate(runs):
            if args.only and args.only not in name:
                continue
            print(f"\n== {name} (workers {workers or 'none: in this process'})", flush=True)
            report = export(settings, RunConfig(episodes=args.episodes, workers=workers), root / f"run{i}", progress=True)
            for line in report.lines():
                print(line)
            busy = sum(report.stage_s.values()) or 1.0
            rows.append((name, workers, report, {k: v / busy for k, v in report.stage_s.items()}))
    finally:
        shutil.rmtree(root, ignore_errors=True)

    print(f"\nExport throughput on {args.task}, {args.episodes} successful episodes per configuration, "
          f"cameras ego+front+wrist at 128x128, {os.cpu_count()} cores here")
    stages = ("predict", "plan", "simulate", "render", "encode", "commit")
    print(f"{'configuration':44s} {'workers':>7s} {'ok/att':>7s} {'wall s':>7s} {'/h/core':>8s} {'x MimicGen':>10s}  "
          + " ".join(f"{s:>8s}" for s in stages))
    for name, workers, report, share in rows:
        rate = report.per_hour_per_core
        print(f"{name:44s} {workers:>7d} {report.new_episodes:>3d}/{report.attempts:<3d} {report.wall_s:>7.1f} {rate:>8.0f} "
              f"{rate / MIMICGEN_PER_HOUR_PER_PROCESS:>10.1f}  " + " ".join(f"{100 * share.get(s, 0):>7.0f}%" for s in stages))
    ray_fast = next((r for r in rows if r[0].startswith("fast: ")), None)
    inline_fast = next((r for r in rows if r[1] == 0), None)
    if ray_fast and inline_fast:
        total = lambda r: r[2].new_episodes / r[2].wall_s  # noqa: E731  episodes per second, all cores
        print(f"\nRay with {ray_fast[1]} workers vs one process (fast configuration): "
              f"{total(ray_fast) / total(inline_fast):.2f}x the episodes per second")


if __name__ == "__main__":
    main()
