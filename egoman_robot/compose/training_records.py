"""EgoMAN-format training records from the simulated scenes (sim_eval/make_training_records.py
is its command line; the module docstring there says what is made and how it is split).

For each task and scene seed: reset the scene, render the ego image as the person sees it (the
robot hidden), make the scripted human demonstration with K samples in that camera's frame,
and turn every sample into its own record with its own timing (its contact and end steps from
the demonstration's meta, its own past motion). Splits are by scene seed (SPLIT_RULE).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from egoman_robot.atomic_write import atomic_write
from egoman_robot.compose.scene_prediction import EGO, person_view_task
from egoman_robot.egoman.camera import Pinhole, upright_pixels
from egoman_robot.egoman.intent_text import action_phrase
from egoman_robot.egoman.records import RecordWaypoint, TrainingRecord, write_records
from egoman_robot.egoman.types import HANDS, STAGES, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.scripted.human_demo import demo_config_for, demonstrate
from egoman_robot.sim.interface import MultiTarget, SimTask
from egoman_robot.sim.registry import MUJOCO_TASKS

GENERATOR = "sim_eval/make_training_records.py"
SPLITS = ("train", "val", "test")
SPLIT_RULE = "seed % 5 == 0 -> test, seed % 5 == 1 -> val, otherwise train (by scene seed: unseen placements in test)"
KITCHEN = "kitchen"


def kitchen_label(target: str) -> str:
    """The provenance task of a kitchen record: "kitchen:<target>"."""
    return f"{KITCHEN}:{target}"


def labels_of(name: str) -> list[str]:
    """The provenance task names a --tasks entry produces (the kitchen: one per target)."""
    return [kitchen_label(t) for t in MUJOCO_TASKS[KITCHEN].info.targets] if name == KITCHEN else [name]


def split_of_seed(seed: int) -> str:
    """The split of a scene seed: 0 mod 5 -> test, 1 mod 5 -> val, else train."""
    return {0: "test", 1: "val"}.get(seed % 5, "train")


def intent_for(task: SimTask, seed: int) -> str:
    """The scene's intent: the task's intents cycling by seed (the kitchen: its target task's own)."""
    intents = MUJOCO_TASKS[task.target].info.intents if isinstance(task, MultiTarget) else task.info.intents
    return intents[seed % len(intents)]


def ego_camera(task, size: int) -> Pinhole:
    """The pinhole model of the task's ego camera for a size x size image."""
    return Pinhole.from_fovy(float(task.model.camera(EGO).fovy[0]), size, size)


def scene_demonstration(task, seed: int, samples: int) -> Prediction:
    """The scripted demonstration of the task's current scene (call after task.reset(seed));
    for the kitchen, of its current target."""
    return demonstrate(task.interaction(), task.ego_calibration(), intent_for(task, seed), samples=samples, seed=seed,
                       config=demo_config_for(task.info))


def scene_demonstrations(task, name: str, seed: int, samples: int) -> list[tuple[str, Prediction]]:
    """(provenance task, demonstration) per record group of a scene: one for a single task,
    one per target for the kitchen (each its target's demonstration; the target is left set to
    the last one)."""
    if name != KITCHEN:
        return [(name, scene_demonstration(task, seed, samples))]
    out = []
    for target in task.info.targets:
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
        waypoints: dict[str, RecordWaypoint] = {}
        for s in STAGES:
            left, right = upright_pixels(camera, pos[steps[s]])  # pos is (T, 2, 3): one pixel per hand
            waypoints[s] = RecordWaypoint(s, steps[s], pos[steps[s]].copy(), (left, right))
        records.append(TrainingRecord(
            intent=pred.intent, acting_hands=pred.acting_hands, image=image, image_root=image_root, past=past,
            future_pos=pos.copy(), future_rot=rot.copy(), waypoints=waypoints,
            action=action_phrase(pred.intent, pred.acting_hands), task=task, seed=seed, split=split, sample=k,
            end_cut=cut))
    return records


@dataclass
class _Tally:
    """What make_records counts while it goes, for the manifest."""

    tasks: list[str]
    by_split: dict[str, list[TrainingRecord]] = field(default_factory=lambda: {s: [] for s in SPLITS})
    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    scenes: dict[str, dict[str, list[int]]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=lambda: {"scene": 0.0, "render": 0.0, "demonstrate": 0.0,
                                                                "write": 0.0})
    invisible_contact: int = 0
    cut_samples: int = 0
    camera: Pinhole | None = None

    def __post_init__(self) -> None:
        labels = self.labels
        self.counts = {s: {label: 0 for label in labels} for s in SPLITS}
        self.scenes = {s: {t: [] for t in self.tasks} for s in SPLITS}

    @property
    def labels(self) -> list[str]:
        return [label for t in self.tasks for label in labels_of(t)]


def _scene_records(task, name: str, seed: int, samples: int, image_size: int, out: Path, drop_cut: bool,
                   tally: _Tally) -> str:
    """Render one scene, demonstrate it and keep its records in the tally; returns its log line."""
    split = split_of_seed(seed)
    t0 = time.perf_counter()
    task.reset(seed)
    t1 = time.perf_counter()
    rgb = task.render(EGO, image_size, image_size)
    image = f"images/{name}_{seed}.png"
    Image.fromarray(rgb).save(out / image)
    t2 = time.perf_counter()
    tally.camera = camera = ego_camera(task, image_size)
    lines = []
    for label, pred in scene_demonstrations(task, name, seed, samples):
        recs = records_of_scene(pred, camera, task=label, seed=seed, split=split, image=image, image_root=out,
                                drop_cut=drop_cut)
        cut = int(sum(sample_steps(pred, k)[2] for k in range(samples)))
        tally.cut_samples += cut
        tally.counts[split][label] += len(recs)
        hand = pred.acting_hands[0]
        hidden = sum(r.waypoints["contact"].uv[HANDS.index(hand)] is None for r in recs)
        tally.invisible_contact += hidden
        steps = ", ".join(f"{r.waypoints['contact'].step}/{r.waypoints['end'].step}" for r in recs)
        prefix = f"{label.split(':', 1)[1]}: " if name == KITCHEN else ""
        lines.append(f"{prefix}{len(recs)} records, contact/end steps {steps}"
                     f"{f', {cut} cut at the window end' + (' (dropped)' if drop_cut else '') if cut else ''}"
                     f"{f', {hidden} with the {hand} wrist outside the image at CONTACT' if hidden else ''}")
        tally.by_split[split].extend(recs)
    t3 = time.perf_counter()
    tally.timings["scene"] += t1 - t0
    tally.timings["render"] += t2 - t1
    tally.timings["demonstrate"] += t3 - t2
    tally.scenes[split][name].append(seed)
    return (f"{name} seed {seed} ({split}): {'; '.join(lines)}"
            f" ({1000 * (t2 - t1):.0f} ms render, {1000 * (t3 - t2):.0f} ms demonstrate)")


def _manifest(tally: _Tally, seeds: list[int], samples: int, image_size: int, files: dict[str, str],
              drop_cut: bool) -> dict:
    return {
        "format": "EgoMAN finetune annotation records (egoman-format.md §1.5), read with "
                  "egoman_robot.egoman.records.read_records(path, image_root=<this folder>)",
        "generator": GENERATOR,
        "parameters": {"tasks": tally.tasks, "seeds": seeds, "samples_per_scene": samples, "image_size": image_size,
                       "render": "ego camera, robot hidden, no shadows",
                       "intent": "task intents[seed % n] (kitchen: per target, its task's intents)"},
        "split_rule": SPLIT_RULE,
        "files": files,
        "images": "images/<task>_<seed>.png (upright ego image; uv in records are its pixels; the kitchen's "
                  "five targets share images/kitchen_<seed>.png)",
        "task_labels": tally.labels,
        "camera": tally.camera.to_dict() if tally.camera is not None else None,
        "counts": {s: {**tally.counts[s], "total": sum(tally.counts[s].values())} for s in SPLITS},
        "scene_seeds": tally.scenes,
        "records_total": sum(len(v) for v in tally.by_split.values()),
        "contact_wrist_outside_image": tally.invisible_contact,
        "samples_end_cut": tally.cut_samples,
        "samples_end_cut_note": "each record ends at its own sample's END (the demonstration's window runs to "
                                "its slowest sample's END); only a sample ending after EgoMAN's last trusted "
                                "step would be cut mid-manipulation there, marked by provenance.end_cut"
                                + (" (dropped)" if drop_cut else ""),
        "timings_s": {k: round(v, 3) for k, v in tally.timings.items()},
    }


def make_records(tasks: list[str], seeds: list[int], samples: int, image_size: int, out: Path,
                 drop_cut: bool = False, log=print) -> dict:
    """Generate everything into `out`; returns the manifest (also written to out/manifest.json)."""
    if samples < 1:
        raise EgomanError(f"samples per scene must be >= 1, got {samples}")
    unknown = [t for t in tasks if t not in MUJOCO_TASKS]
    if unknown:
        raise EgomanError(f"unknown MuJoCo task {unknown[0]!r}; known: {', '.join(MUJOCO_TASKS)}")
    (out / "images").mkdir(parents=True, exist_ok=True)
    tally = _Tally(list(tasks))
    total, n = len(tasks) * len(seeds), 0
    for name in tasks:
        t = time.perf_counter()
        task = person_view_task(name)
        tally.timings["scene"] += time.perf_counter() - t
        try:
            for seed in seeds:
                n += 1
                log(f"[{n}/{total}] " + _scene_records(task, name, seed, samples, image_size, out, drop_cut, tally))
        finally:
            task.close()
    t = time.perf_counter()
    files = {}
    for split in SPLITS:
        path = out / f"records_{split}.pkl"
        write_records(tally.by_split[split], path)
        files[split] = path.name
    tally.timings["write"] = time.perf_counter() - t
    manifest = _manifest(tally, seeds, samples, image_size, files, drop_cut)
    with atomic_write(out / "manifest.json") as fh:
        fh.write((json.dumps(manifest, indent=2) + "\n").encode())
    return manifest
