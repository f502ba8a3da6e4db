"""Make EgoMAN-format training records from the simulated scenes.

    python sim_eval/make_training_records.py [--tasks open-cabinet,open-drawer] [--seeds 50]
        [--first-seed 0] [--samples-per-scene 4] [--image-size 224] [--drop-cut] --out out/training_records

For each task and scene seed: reset the scene, render the ego image as the person sees it (the
robot hidden) to OUT/images/<task>_<seed>.png, make the scripted human demonstration
(egoman_robot/scripted/human_demo.py) with K samples in that camera's frame, and turn every
SAMPLE into its own record with its own timing (its contact and end steps from the
demonstration's meta, its own past motion). The records are written in the official EgoMAN
finetune annotation layout (egoman-format.md §1.5; egoman_robot/egoman/records.py), one file per
split: OUT/records_{train,val,test}.pkl, plus OUT/manifest.json (parameters, counts per split
and task, the camera, the timings).

Splits are by scene seed, so the test split holds object placements never seen in training:
    seed % 5 == 0 -> test,  seed % 5 == 1 -> val,  otherwise -> train   (60/20/20)
Every sample of a scene lands in the same split.

The kitchen (--tasks kitchen; egoman_robot/sim/tasks/kitchen.py) holds all five objects: per
seed ONE ego image, OUT/images/kitchen_<seed>.png, and for EVERY one of its five targets the
demonstration of that target (its own task's intents, cycling by seed) with K samples, all
records sharing the image; their provenance task is "kitchen:<target>" (e.g.
"kitchen:open-fridge"), so evaluations can group by target.

Each record's future is cut at its own sample's END: the demonstration's window runs to its
slowest sample's END, so no record ends mid-manipulation. Only an END beyond EgoMAN's last
trusted step (43) would be cut at the window's end: such records would carry provenance
end_cut=True (--drop-cut leaves them out); with the default DemoConfig there are none.

The ego image is the upright image (OpenCV camera, x right, y down): the records' uv are its
integer pixels (pinhole, the scene's fovy), -1000 where a wrist does not project into it. The
intent cycles through the task's intents by seed (intents[seed % n]).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from egoman_robot.compose.scene_prediction import IMAGE_SIZE
from egoman_robot.compose.training_records import (  # noqa: F401  (the tests read these through the script)
    KITCHEN,
    SPLIT_RULE,
    SPLITS,
    ego_camera,
    kitchen_label,
    labels_of,
    make_records,
    records_of_scene,
    sample_steps,
    scene_demonstration,
    scene_demonstrations,
    split_of_seed,
)
from egoman_robot.errors import EgomanError
from egoman_robot.sim.registry import MUJOCO_TASKS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default=",".join(MUJOCO_TASKS), help="comma-separated MuJoCo task names")
    parser.add_argument("--seeds", type=int, default=10, help="number of scene seeds per task")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--samples-per-scene", type=int, default=4, help="K: demonstration samples (records) per scene")
    parser.add_argument("--image-size", type=int, default=IMAGE_SIZE, help="square ego image size in pixels")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--drop-cut", action="store_true",
                        help="leave out samples whose manipulation outlasts the demonstration window (END cut short; "
                             "only an END past EgoMAN's last trusted step)")
    args = parser.parse_args(argv)
    tasks = [t for t in args.tasks.split(",") if t]
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    start = time.perf_counter()
    try:
        manifest = make_records(tasks, seeds, args.samples_per_scene, args.image_size, args.out, args.drop_cut)
    except EgomanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    c, tm = manifest["counts"], manifest["timings_s"]
    print(f"\nWrote {manifest['records_total']} records from {len(tasks)} tasks x {len(seeds)} seeds "
          f"(K={args.samples_per_scene}) to {args.out}/:")
    for split in SPLITS:
        per_task = ", ".join(f"{t} {c[split][t]}" for t in manifest["task_labels"])
        print(f"  {manifest['files'][split]:18s} {c[split]['total']:6d} records ({per_task})")
    print(f"  images/            {len(tasks) * len(seeds):6d} PNGs, {args.image_size}x{args.image_size}, robot hidden")
    print("  manifest.json")
    print(f"Split rule: {SPLIT_RULE}")
    if manifest["samples_end_cut"]:
        print(f"Note: {manifest['samples_end_cut']} samples end after EgoMAN's last trusted step: their END is where "
              f"the window ends, mid-manipulation ({'dropped' if args.drop_cut else 'kept, provenance end_cut=True'})")
    if manifest["contact_wrist_outside_image"]:
        print(f"Note: {manifest['contact_wrist_outside_image']} records have the acting wrist outside the image at "
              "CONTACT (uv -1000; EgoMAN's step-6 filter would drop them)")
    print(f"Time: scene build/reset {tm['scene']:.2f} s, render {tm['render']:.2f} s, "
          f"demonstrate {tm['demonstrate']:.2f} s, write {tm['write']:.2f} s; total {time.perf_counter() - start:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
