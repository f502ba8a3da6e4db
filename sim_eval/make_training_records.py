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
import json
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from egoman_robot.egoman.records import (
    Pinhole,
    RecordWaypoint,
    TrainingRecord,
    action_phrase,
    upright_pixels,
    write_records,
)
from egoman_robot.egoman.types import STAGES, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.scripted.human_demo import demo_config_for, demonstrate
from egoman_robot.sim.registry import MUJOCO_TASKS, make_task
from egoman_robot.sim.render import PERSON_VIEW

SPLITS = ("train", "val", "test")
SPLIT_RULE = "seed % 5 == 0 -> test, seed % 5 == 1 -> val, otherwise train (by scene seed: unseen placements in test)"
EGO = "ego"
KITCHEN = "kitchen"


def kitchen_label(target: str) -> str:
    """The provenance task of a kitchen record: "kitchen:<target>"."""
    return f"{KITCHEN}:{target}"


def labels_of(name: str) -> list[str]:
    """The provenance task names a --tasks entry produces (the kitchen: one per target)."""
    return [kitchen_label(t) for t in MUJOCO_TASKS[KITCHEN].targets] if name == KITCHEN else [name]


def split_of_seed(seed: int) -> str:
    """The split of a scene seed: 0 mod 5 -> test, 1 mod 5 -> val, else train."""
    return {0: "test", 1: "val"}.get(seed % 5, "train")


def intent_for(task, seed: int) -> str:
    """The scene's intent: the task's intents cycling by seed (the kitchen: its target task's own)."""
    target = getattr(task, "target", None)
    intents = MUJOCO_TASKS[target].info.intents if target is not None else task.info.intents
    return intents[seed % len(intents)]


def ego_camera(task, size: int) -> Pinhole:
    """The pinhole model of the task's ego camera for a size x size image."""
    return Pinhole.from_fovy(float(task.model.camera(EGO).fovy[0]), size, size)


def scene_demonstration(task, seed: int, samples: int) -> Prediction:
    """The scripted demonstration of the task's current scene (call after task.reset(seed));
    for the kitchen, of its current target."""
    return demonstrate(task.interaction(), task.ego_calibration(), intent_for(task, seed), samples=samples, seed=seed,
                       config=demo_config_for(task))


def scene_demonstrations(task, name: str, seed: int, samples: int) -> list[tuple[str, Prediction]]:
    """(provenance task, demonstration) per record group of a scene: one for a single task,
    one per target for the kitchen (each its target's demonstration; the target is left set to
    the last one)."""
    if name != KITCHEN:
        return [(name, scene_demonstration(task, seed, samples))]
    out = []
    for target in task.targets:
        task.set_target(target)
        out.append((kitchen_label(target), scene_demonstration(task, seed, samples)))
    return out


def sample_steps(pred: Prediction, k: int) -> tuple[int, int, bool]:
    """Sample k's (contact, end, cut) steps: its own from the meta if there, else the shared
    waypoints. END is cut to the trajectory's last step (cut = True: the sample's manipulation
    ends after the demonstration's window, which runs to the slowest sample's END but stops at
    EgoMAN's last trusted step), CONTACT to END."""
    last = pred.trajectory.num_steps - 1
    meta = pred.meta
    end = int(meta["sample_end_step"][k]) if "sample_end_step" in meta else pred.end_step
    contact = int(meta["sample_contact_step"][k]) if "sample_contact_step" in meta else pred.contact_step
    cut = end > last
    end = int(np.clip(end, 1, last))
    return int(np.clip(contact, 0, end)), end, cut


def records_of_scene(pred: Prediction, camera, *, task: str, seed: int, split: str, image: str,
                     image_root: Path, drop_cut: bool = False) -> list[TrainingRecord]:
    """One record per sample of a demonstration (drop_cut: leave out samples whose END was cut)."""
    pasts = pred.meta.get("sample_past_motion")
    records = []
    for k in range(pred.trajectory.num_samples):
        contact, end, cut = sample_steps(pred, k)
        if cut and drop_cut:
            continue
        past = pasts[k] if pasts is not None else pred.past_motion
        if past is None:
            raise EgomanError(f"{task} seed {seed}: the demonstration has no past motion")
        pos = pred.trajectory.pos_cam[k, : end + 1]
        rot = pred.trajectory.rot_cam[k, : end + 1]
        steps = {"start": 0, "contact": contact, "end": end}
        waypoints = {s: RecordWaypoint(s, steps[s], pos[steps[s]].copy(), upright_pixels(camera, pos[steps[s]]))
                     for s in STAGES}
        records.append(TrainingRecord(
            intent=pred.intent, acting_hands=pred.acting_hands, image=image, image_root=image_root, past=past,
            future_pos=pos.copy(), future_rot=rot.copy(), waypoints=waypoints,
            action=action_phrase(pred.intent, pred.acting_hands), task=task, seed=seed, split=split, sample=k,
            end_cut=cut))
    return records


def make_records(tasks: list[str], seeds: list[int], samples: int, image_size: int, out: Path,
                 drop_cut: bool = False, log=print) -> dict:
    """Generate everything into `out`; returns the manifest (also written to out/manifest.json)."""
    if samples < 1:
        raise EgomanError(f"--samples-per-scene must be >= 1, got {samples}")
    unknown = [t for t in tasks if t not in MUJOCO_TASKS]
    if unknown:
        raise EgomanError(f"unknown MuJoCo task {unknown[0]!r}; known: {', '.join(MUJOCO_TASKS)}")
    images = out / "images"
    images.mkdir(parents=True, exist_ok=True)
    by_split: dict[str, list[TrainingRecord]] = {s: [] for s in SPLITS}
    labels = [label for t in tasks for label in labels_of(t)]
    counts = {s: {label: 0 for label in labels} for s in SPLITS}
    scenes = {s: {t: [] for t in tasks} for s in SPLITS}
    timings = {"scene": 0.0, "render": 0.0, "demonstrate": 0.0, "write": 0.0}
    invisible_contact = cut_samples = 0
    total, n = len(tasks) * len(seeds), 0
    camera = None
    for name in tasks:
        t = time.perf_counter()
        task = make_task(name, render_options=PERSON_VIEW)
        timings["scene"] += time.perf_counter() - t
        try:
            for seed in seeds:
                n += 1
                split = split_of_seed(seed)
                t0 = time.perf_counter()
                task.reset(seed)
                t1 = time.perf_counter()
                rgb = task.render(EGO, image_size, image_size)
                image = f"images/{name}_{seed}.png"
                Image.fromarray(rgb).save(out / image)
                t2 = time.perf_counter()
                camera = ego_camera(task, image_size)
                scene_records = []
                for label, pred in scene_demonstrations(task, name, seed, samples):
                    recs = records_of_scene(pred, camera, task=label, seed=seed, split=split, image=image,
                                            image_root=out, drop_cut=drop_cut)
                    cut = int(sum(sample_steps(pred, k)[2] for k in range(samples)))
                    cut_samples += cut
                    counts[split][label] += len(recs)
                    hand = pred.acting_hands[0]
                    h = ("left", "right").index(hand)
                    hidden = sum(r.waypoints["contact"].uv[h] is None for r in recs)
                    invisible_contact += hidden
                    steps = ", ".join(f"{r.waypoints['contact'].step}/{r.waypoints['end'].step}" for r in recs)
                    prefix = f"{label.split(':', 1)[1]}: " if name == KITCHEN else ""
                    scene_records.append(f"{prefix}{len(recs)} records, contact/end steps {steps}"
                                         f"{f', {cut} cut at the window end' + (' (dropped)' if drop_cut else '') if cut else ''}"
                                         f"{f', {hidden} with the {hand} wrist outside the image at CONTACT' if hidden else ''}")
                    by_split[split].extend(recs)
                t3 = time.perf_counter()
                timings["scene"] += t1 - t0
                timings["render"] += t2 - t1
                timings["demonstrate"] += t3 - t2
                scenes[split][name].append(seed)
                log(f"[{n}/{total}] {name} seed {seed} ({split}): {'; '.join(scene_records)}"
                    f" ({1000 * (t2 - t1):.0f} ms render, {1000 * (t3 - t2):.0f} ms demonstrate)")
        finally:
            task.close()

    t = time.perf_counter()
    files = {}
    for split in SPLITS:
        path = out / f"records_{split}.pkl"
        write_records(by_split[split], path)
        files[split] = path.name
    timings["write"] = time.perf_counter() - t
    manifest = {
        "format": "EgoMAN finetune annotation records (egoman-format.md §1.5), read with "
                  "egoman_robot.egoman.records.read_records(path, image_root=<this folder>)",
        "generator": "sim_eval/make_training_records.py",
        "parameters": {"tasks": tasks, "seeds": seeds, "samples_per_scene": samples, "image_size": image_size,
                       "render": "ego camera, robot hidden, no shadows",
                       "intent": "task intents[seed % n] (kitchen: per target, its task's intents)"},
        "split_rule": SPLIT_RULE,
        "files": files,
        "images": "images/<task>_<seed>.png (upright ego image; uv in records are its pixels; the kitchen's "
                  "five targets share images/kitchen_<seed>.png)",
        "task_labels": labels,
        "camera": camera.to_dict() if camera is not None else None,
        "counts": {s: {**counts[s], "total": sum(counts[s].values())} for s in SPLITS},
        "scene_seeds": scenes,
        "records_total": sum(len(v) for v in by_split.values()),
        "contact_wrist_outside_image": invisible_contact,
        "samples_end_cut": cut_samples,
        "samples_end_cut_note": "each record ends at its own sample's END (the demonstration's window runs to "
                                "its slowest sample's END); only a sample ending after EgoMAN's last trusted "
                                "step would be cut mid-manipulation there, marked by provenance.end_cut"
                                + (" (dropped: --drop-cut)" if drop_cut else ""),
        "timings_s": {k: round(v, 3) for k, v in timings.items()},
    }
    tmp = out / ".manifest.json.tmp"
    tmp.write_text(json.dumps(manifest, indent=2) + "\n")
    tmp.replace(out / "manifest.json")
    return manifest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default=",".join(MUJOCO_TASKS), help="comma-separated MuJoCo task names")
    parser.add_argument("--seeds", type=int, default=10, help="number of scene seeds per task")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--samples-per-scene", type=int, default=4, help="K: demonstration samples (records) per scene")
    parser.add_argument("--image-size", type=int, default=224, help="square ego image size in pixels")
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
