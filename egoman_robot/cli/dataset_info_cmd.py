"""`egoman-robot dataset-info`: what a LeRobot dataset (an export or any other) holds, and previews.

Its options and their checks: cli/options/dataset_info.py."""

from __future__ import annotations

import argparse
import json

from egoman_robot.export.info import summarize, write_force_histogram, write_previews


def run(args: argparse.Namespace) -> int:
    summary = summarize(args.dir)  # validates DIR before anything is decoded
    previews = write_previews(args.dir, args.previews, args.episode, args.frames) if args.previews else []
    histogram = write_force_histogram(args.dir, args.previews) if args.previews else None
    previews += [histogram] if histogram is not None else []
    if args.json:
        data = summary.to_json()
        if args.previews:
            data["previews"] = [str(p) for p in previews]
        print(json.dumps(data, indent=1))
        return 0
    for line in summary.lines():
        print(line)
    if previews:
        print(f"previews of episode {args.episode} in {args.previews}: " + ", ".join(p.name for p in previews))
    return 0
