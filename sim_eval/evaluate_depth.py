"""Anchoring without privileged knowledge: `rigid`, `depth` and `snap` side by side on held-out
seeds, with the built-in predictor.

    python sim_eval/evaluate_depth.py [--tasks open-cabinet,...,kitchen,kitchen:open-drawer] [--seeds 7000-7009]
        [--modes rigid,depth,snap] [--selection first] [--out sim_eval/results/depth_anchoring.json]

For every task (`kitchen`: each of its five objects in turn) and seed: predict once from the
scene's ego image and the person's past motion (K = 10; the report's rows so far: 150 flow steps), then plan and roll out
that one prediction in each mode (the stiff controller, the default of rollouts). `rigid`: the
prediction alone places the contact; `depth`: one depth frame of the robot's ego camera corrects
it (compose/depth_anchoring.py; no grasp sites, bodies or segmentation read); `snap`: the known
grasp site nearest the predicted contact anchors it.

Seeds 7000-7009 are used by nothing else (policy evaluation uses 5000-5019, the force table
3000-3019, data-scaling exports 10000 on, the predictor's held-out split seed % 5 == 0 below 60).

The contact error, in `depth` episodes: the distance from the predicted CONTACT tool point
(before) and from the corrected one (after) to the target's grasp site (the evaluation reads the
site; the mode does not). Each episode's row is written to --out as it ends; a rerun skips the
rows there (it resumes; runs over different --tasks may share the file, each row is added
under a lock), and a plot (success per mode, contact error before and after) is saved
beside the JSON.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from egoman_robot.atomic_write import atomic_path
from egoman_robot.compose.episodes import EpisodeConfig, run_episode
from egoman_robot.compose.scene_prediction import person_view_task, predict_in_scene
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.predict import Predictor
from egoman_robot.predictor.sampling import SamplingConfig

TASKS = ("open-cabinet", "open-drawer", "close-laptop", "open-fridge", "pick-bottle", "kitchen")
MODES = ("rigid", "depth", "snap")
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "depth_anchoring.json"


def seed_range(text: str) -> list[int]:
    first, _, last = text.partition("-")
    return list(range(int(first), int(last or first) + 1))


def _save(path: Path, report: dict) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(report, indent=1) + "\n")


@contextmanager
def _locked(path: Path) -> Iterator[dict]:
    """The report at `path` (empty if none), read under an exclusive lock and written back at the
    end: several runs (shards of the tasks) may share one file."""
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        report = json.loads(path.read_text()) if path.is_file() else {}
        yield report
        _save(path, report)


def episode_row(task, seed: int, mode: str, prediction, selection: str) -> dict:
    t0 = time.perf_counter()
    row: dict = {"seed": seed, "mode": mode}
    try:
        ep = run_episode(task, seed, EpisodeConfig(mode=mode, selection=selection), prediction=prediction)
    except EgomanError as e:
        return {**row, "success": False, "error": str(e)[:200], "seconds": round(time.perf_counter() - t0, 1)}
    row.update(success=bool(ep.rollout.success), progress=round(float(ep.rollout.progress), 4),
               peak_force_n=round(float(ep.rollout.peak_contact_force), 1), sample=ep.planned.sample)
    depth = ep.planned.plan.header.get("depth")
    if depth:
        task.reset(seed)  # the scene as it was planned in (the rollout moved the object)
        site = np.asarray(task.interaction().grasp_pos)  # the evaluation's ground truth, after the fact
        c = next(iter(depth["contacts"].values()))
        row.update(fitted=c["fitted"], shift_cm=round(100 * c["shift_m"], 2), pixel=c["pixel"],
                   error_before_cm=round(100 * float(np.linalg.norm(np.asarray(c["predicted"]) - site)), 2),
                   error_after_cm=round(100 * float(np.linalg.norm(np.asarray(c["corrected"]) - site)), 2))
    row["seconds"] = round(time.perf_counter() - t0, 1)
    return row


OBJECTS = TASKS[:-1]  # the single tasks, and the kitchen's objects in the same order


def _order(key: str) -> tuple[int, int]:
    name, _, target = key.partition(":")
    return (TASKS.index(name) if name in TASKS else len(TASKS), OBJECTS.index(target) if target in OBJECTS else -1)


def summarize(rows: list[dict], modes: tuple[str, ...]) -> dict:
    out: dict = {}
    for key in sorted(dict.fromkeys(r["key"] for r in rows), key=_order):
        mine = [r for r in rows if r["key"] == key]
        entry: dict = {m: {"success": sum(r["success"] for r in mine if r["mode"] == m),
                           "episodes": sum(r["mode"] == m for r in mine)} for m in modes}
        depth = [r for r in mine if r["mode"] == "depth" and "error_before_cm" in r]
        if depth:
            before, after = np.array([r["error_before_cm"] for r in depth]), np.array([r["error_after_cm"] for r in depth])
            stats = {"mean": np.mean, "median": np.median, "max": np.max}
            entry["contact_error_cm"] = {f"{when}_{name}": round(float(fn(values)), 2) for name, fn in stats.items()
                                         for when, values in (("before", before), ("after", after))}
            entry["contact_error_cm"]["fits"] = {f: sum(r["fitted"] == f for r in depth)
                                                 for f in sorted({r["fitted"] for r in depth})}
        out[key] = entry
    return out


def print_table(summary: dict, modes: tuple[str, ...]) -> None:
    print(f"\n{'task':26s} " + " ".join(f"{m:>7s}" for m in modes) + "   contact error cm before -> after (mean, max); fits")
    for key, e in summary.items():
        cells = " ".join(f"{e[m]['success']:>4d}/{e[m]['episodes']:<2d}" for m in modes)
        ce = e.get("contact_error_cm")
        extra = (f"   {ce['before_mean']:.1f} -> {ce['after_mean']:.1f} ({ce['before_max']:.1f} -> {ce['after_max']:.1f}); "
                 f"{ce['fits']}" if ce else "")
        print(f"{key:26s} {cells}{extra}")


def plot(summary: dict, modes: tuple[str, ...], path: Path) -> None:
    from matplotlib.figure import Figure

    keys = list(summary)
    fig = Figure(figsize=(11, 4.2))
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    x = np.arange(len(keys))
    width = 0.8 / len(modes)
    for i, m in enumerate(modes):
        ax.bar(x + (i - (len(modes) - 1) / 2) * width, [summary[k][m]["success"] for k in keys], width, label=m)
    ax.set_xticks(x, [k.replace("kitchen:", "k:") for k in keys], rotation=35, ha="right", fontsize=8)
    ax.set_ylabel("successes")
    ax.set_title("success per task")
    ax.legend(fontsize=8)
    ce = [summary[k].get("contact_error_cm") for k in keys]
    bx.bar(x - 0.2, [c["before_mean"] if c else 0 for c in ce], 0.4, label="predicted")
    bx.bar(x + 0.2, [c["after_mean"] if c else 0 for c in ce], 0.4, label="depth-corrected")
    bx.set_xticks(x, [k.replace("kitchen:", "k:") for k in keys], rotation=35, ha="right", fontsize=8)
    bx.set_ylabel("mean distance to the grasp site (cm)")
    bx.set_title("contact error")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--seeds", default="7000-7009", help="FIRST-LAST (inclusive)")
    p.add_argument("--modes", default=",".join(MODES))
    p.add_argument("--selection", default="first", help="plan selection (compose.planning.select_samples)")
    p.add_argument("--checkpoint", type=Path, help="predictor.pt (default: the shipped checkpoint)")
    p.add_argument("--flow-steps", type=int, help="the predictor's flow steps (default: those --out's rows were made "
                   "with, else the predictor's default): every row of a report is predicted alike")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--report", action="store_true", help="only print the table and save the plot of --out's rows")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    modes = tuple(m for m in args.modes.split(",") if m)
    if args.report:
        with _locked(args.out) as report:
            summary = report["summary"] = summarize(report.get("rows", []), modes)
        print_table(summary, modes)
        plot(summary, modes, args.out.with_suffix(".png"))
        return 0
    seeds = seed_range(args.seeds)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    predictor = Predictor.load(args.checkpoint)
    with _locked(args.out) as report:
        done = {(r["key"], r["seed"], r["mode"]) for r in report.get("rows", [])}
        made_with = report.get("sampling", {}).get("flow_steps") if report.get("rows") else None
        steps = args.flow_steps or made_with or SamplingConfig.flow_steps
        if made_with and steps != made_with:
            raise SystemExit(f"{args.out}'s rows were predicted with {made_with} flow steps, not {steps}: use another --out")
        sampling = SamplingConfig(flow_steps=steps)
        report.update(checkpoint=predictor.source, seeds=[seeds[0], seeds[-1]], selection=args.selection,
                      sampling={"samples": sampling.samples, "flow_steps": sampling.flow_steps})
    t_start = time.perf_counter()
    for entry in [t for t in args.tasks.split(",") if t]:
        name, _, only = entry.partition(":")  # "kitchen:open-drawer": that object of the kitchen only
        task = person_view_task(name)
        try:
            for target in task.info.targets or (None,):
                if only and target != only:
                    continue
                if target is not None:
                    task.set_target(target)
                key = name if target is None else f"{name}:{target}"
                for seed in seeds:
                    todo = [m for m in modes if (key, seed, m) not in done]
                    if not todo:
                        continue
                    prediction = predict_in_scene(predictor, task, seed, sampling=sampling).prediction
                    for mode in todo:
                        row = {"key": key, **episode_row(task, seed, mode, prediction, args.selection)}
                        with _locked(args.out) as report:
                            report["rows"] = report.get("rows", []) + [row]
                            report["summary"] = summarize(report["rows"], modes)
                        extra = f" {row.get('fitted')} {row.get('error_before_cm')} -> {row.get('error_after_cm')} cm" \
                            if "fitted" in row else ""
                        print(f"  {key} seed {seed} {mode}: {'success' if row['success'] else 'failure'} "
                              f"{row.get('error', '')}{extra} ({row['seconds']} s)", flush=True)
        finally:
            task.close()
    with _locked(args.out) as report:
        summary = report["summary"] = summarize(report.get("rows", []), modes)
    print_table(summary, modes)
    plot(summary, modes, args.out.with_suffix(".png"))
    print(f"\nwrote {args.out} and {args.out.with_suffix('.png')} ({time.perf_counter() - t_start:.0f} s this run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
