"""The suite's contact-force table: per task, the plan-following baseline's success and its peak
robot contact force (median, 95th percentile, maximum) on held-out seeds, and where the peaks
happen (the plan segment of each episode's peak).

    python sim_eval/force_table.py [--tasks open-cabinet,...] [--seeds 20] [--first-seed 3000]
        [--controller stiff|compliant] [--solve-every N]
        --out out/force_table_stiff.jsonl

Predictions: the built-in predictor with `snap` retargeting in our MuJoCo tasks and the kitchen
(its five objects in turn), the scripted human demonstrations with `anchored` retargeting in the
robosuite tasks (the predictor was trained on our scenes only). The sample executed is the
export's default (`first`: medoid first, the first clean plan). One JSON line per episode is
appended to --out as it finishes (with the plan's duration and the wall time of the scene reset
and planning); a rerun skips the episodes already there with the same --solve-every (resume),
then prints the table and writes it beside --out as .json and a box plot .png. --solve-every
plans with IK solves every N control steps instead of IKConfig.solve_every.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from egoman_robot.cli.args import Ranged
from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.episodes import EpisodeConfig, run_episode
from egoman_robot.compose.planning import PlanningConfig
from egoman_robot.errors import EgomanError
from egoman_robot.ik.config import IKConfig
from egoman_robot.output_paths import check_paths
from egoman_robot.plan.plan_file import SEGMENT_NAMES
from egoman_robot.sim.registry import MUJOCO_TASKS, ROBOSUITE_TASKS, make_task

TASKS = ("open-cabinet", "open-drawer", "close-laptop", "open-fridge", "pick-bottle", "kitchen",
         "robosuite-door", "robosuite-lift", "robosuite-two-arm-lift")
FIRST_SEED = 3000  # held out: the predictor's records used seeds 0-59, the evaluations 0-49 and 1000+


def _episode_row(name: str, target: str | None, seed: int, controller: str, predictor,
                 planning: PlanningConfig = PlanningConfig()) -> dict:
    from egoman_robot.compose.scene_prediction import person_view_task, predict_in_scene

    mujoco = name in MUJOCO_TASKS
    task = person_view_task(name) if mujoco else make_task(name)
    try:
        if target is not None:
            task.set_target(target)
        prediction = predict_in_scene(predictor, task, seed).prediction if mujoco else None
        config = EpisodeConfig(mode="snap" if mujoco else "anchored", selection="first", planning=planning,
                               rollout=RolloutConfig(controller=controller))
        start = time.perf_counter()
        try:
            episode = run_episode(task, seed, config, prediction)
        except EgomanError as exc:
            return {"task": name, "target": target, "seed": seed, "planned": False, "success": False,
                    "reason": str(exc)[:200]}
        run = episode.rollout
        peak_step = int(np.argmax(run.contact_force)) if len(run.contact_force) else 0
        free = run.free_space_tracking_error()
        return {"task": name, "target": target, "seed": seed, "planned": True, "success": bool(run.success),
                "progress": round(run.progress, 4), "peak_contact_force_n": round(run.peak_contact_force, 2),
                "peak_segment": SEGMENT_NAMES[int(run.segment[peak_step])], "peak_t_s": round(float(run.t[peak_step]), 3),
                "tracking_mean_mm": round(1000 * run.tracking_error()["mean_m"], 2),
                "tracking_max_mm": round(1000 * run.tracking_error()["max_m"], 2),
                "free_tracking_mean_mm": round(1000 * free["mean_m"], 2),
                "free_tracking_max_mm": round(1000 * free["max_m"], 2),
                "plan_duration_s": round(float(episode.planned.plan.feasibility["duration_s"]), 3),
                "plan_wall_s": round(episode.plan_s, 3), "wall_s": round(time.perf_counter() - start, 2)}
    finally:
        task.close()


def _jobs(tasks: list[str], seeds: list[int]) -> list[tuple[str, str | None, int]]:
    jobs = []
    for name in tasks:
        targets = MUJOCO_TASKS[name].info.targets if name in MUJOCO_TASKS else ()
        for i, seed in enumerate(seeds):
            jobs.append((name, targets[i % len(targets)] if targets else None, seed))
    return jobs


def summarize(rows: list[dict], tasks: list[str]) -> dict:
    table = {}
    for name in tasks:
        mine = [r for r in rows if r["task"] == name]
        forces = np.array([r["peak_contact_force_n"] for r in mine if r["planned"]])
        segments: dict[str, int] = {}
        for r in mine:
            if r["planned"]:
                segments[r["peak_segment"]] = segments.get(r["peak_segment"], 0) + 1
        table[name] = {
            "episodes": len(mine), "success": sum(r["success"] for r in mine),
            "unplannable": sum(not r["planned"] for r in mine),
            "median_n": round(float(np.median(forces)), 1) if forces.size else None,
            "p95_n": round(float(np.percentile(forces, 95)), 1) if forces.size else None,
            "max_n": round(float(forces.max()), 1) if forces.size else None,
            "peak_segments": segments,
            "free_tracking_mean_mm": round(float(np.mean([r["free_tracking_mean_mm"] for r in mine if r["planned"]])), 2)
            if forces.size else None,
            "free_tracking_max_mm": round(float(np.max([r["free_tracking_max_mm"] for r in mine if r["planned"]])), 2)
            if forces.size else None,
        }
    return table


def print_table(table: dict, controller: str) -> None:
    print(f"\nPlan-following baseline, controller {controller}: success and peak robot contact force")
    print(f"{'task':24s} {'success':>8s} {'median N':>9s} {'p95 N':>8s} {'max N':>8s} {'free-space tracking mm':>23s}  peaks in")
    for name, t in table.items():
        track = (f"{t['free_tracking_mean_mm']:.1f} / {t['free_tracking_max_mm']:.1f}"
                 if t["free_tracking_mean_mm"] is not None else "-")
        print(f"{name:24s} {t['success']:>4d}/{t['episodes']:<3d} {t['median_n'] or 0:9.1f} {t['p95_n'] or 0:8.1f} "
              f"{t['max_n'] or 0:8.1f} {track:>23s}  "
              + ", ".join(f"{k} {v}" for k, v in sorted(t["peak_segments"].items())))


def plot(runs: dict[str, list[dict]], tasks: list[str], path: Path, title: str) -> None:
    """Box plots of the per-episode peak forces, one box per task and run (label -> rows)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.5))
    ax = fig.add_subplot()
    width = 0.8 / len(runs)
    colors = ("#999999", "#1f77b4", "#2ca02c")
    for i, (label, rows) in enumerate(runs.items()):
        data = [[max(r["peak_contact_force_n"], 1.0) for r in rows if r["task"] == name and r["planned"]] or [1.0]
                for name in tasks]
        positions = np.arange(len(tasks)) + (i - (len(runs) - 1) / 2) * width
        box = ax.boxplot(data, positions=positions, widths=width * 0.9, whis=(0, 100), patch_artist=True)
        for patch in box["boxes"]:
            patch.set_facecolor(colors[i % len(colors)])
        ax.plot([], [], color=colors[i % len(colors)], lw=6, label=label)
    ax.set_xticks(range(len(tasks)), tasks, rotation=25, ha="right", fontsize=8)
    ax.set_yscale("log")
    ax.set_ylim(1.0, 2000.0)
    for y, label in ((50, "median goal 50 N"), (150, "max goal 150 N")):
        ax.axhline(y, ls="--", lw=0.8, color="gray")
        ax.text(len(tasks) - 0.5, y, label, fontsize=7, va="bottom", ha="right", color="gray")
    ax.set_ylabel("peak robot contact force per episode (N)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _read(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=FIRST_SEED)
    p.add_argument("--controller", default=RolloutConfig.controller, choices=("stiff", "compliant"))
    p.add_argument("--solve-every", type=Ranged(int, 1, 10**6), default=IKConfig.solve_every, help="IKConfig.solve_every")
    p.add_argument("--out", type=Path, required=True, help="JSON lines, one per episode (appended; resumes)")
    p.add_argument("--before", type=Path, help="another run's JSON lines (e.g. the stiff controller's): shown beside it")
    args = p.parse_args(argv)
    tasks = [t for t in args.tasks.split(",") if t]
    unknown = [t for t in tasks if t not in MUJOCO_TASKS and t not in ROBOSUITE_TASKS]
    if unknown:
        print(f"error: unknown task {unknown[0]!r}", file=sys.stderr)
        return 2
    try:  # before the predictor loads: the lines, the table (.json) and the plot (.png)
        check_paths({"--out": (args.out, "file"), "--out's table": (args.out.with_suffix(".json"), "file"),
                     "--out's plot": (args.out.with_suffix(".png"), "file")})
    except EgomanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    planning = PlanningConfig(ik=IKConfig(solve_every=args.solve_every))
    import torch

    from egoman_robot.predictor.predict import Predictor

    torch.set_num_threads(1)
    predictor = Predictor.load()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    def this_run(row: dict) -> bool:  # rows of earlier runs with other IK settings share no episode with this one
        return row.get("solve_every", IKConfig.solve_every) == args.solve_every

    done = {(r["task"], r["seed"]) for r in _read(args.out) if this_run(r)}
    jobs = [j for j in _jobs(tasks, seeds) if (j[0], j[2]) not in done]
    start = time.perf_counter()
    for n, (name, target, seed) in enumerate(jobs, 1):
        row = _episode_row(name, target, seed, args.controller, predictor, planning)
        row.update(controller=args.controller, solve_every=args.solve_every)
        with args.out.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(f"[{n}/{len(jobs)}] {name}{':' + target if target else ''} seed {seed}: "
              f"{'success' if row['success'] else 'failure'}, peak {row.get('peak_contact_force_n', '-')} N "
              f"({row.get('peak_segment', row.get('reason', ''))}), {time.perf_counter() - start:.0f} s", flush=True)
    def ours(path: Path) -> list[dict]:
        return [r for r in _read(path) if r["task"] in tasks and r["seed"] in seeds
                and (path != args.out or this_run(r))]

    rows = ours(args.out)
    table = summarize(rows, tasks)
    runs = {f"{args.controller} (this run)": rows}
    result = {"controller": args.controller, "solve_every": args.solve_every, "seeds": seeds, "table": table}
    if args.before:
        before = ours(args.before)
        print_table(summarize(before, tasks), f"{before[0]['controller'] if before else '?'} ({args.before.name})")
        runs = {f"before: {args.before.stem}": before, **runs}
        result["before"] = {"file": str(args.before), "table": summarize(before, tasks)}
    print_table(table, args.controller)
    summary = args.out.with_suffix(".json")
    summary.write_text(json.dumps(result, indent=1))
    png = args.out.with_suffix(".png")
    plot(runs, tasks, png, f"peak robot contact force per episode, seeds {seeds[0]}-{seeds[-1]}")
    print(f"wrote {summary} and {png}; {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
