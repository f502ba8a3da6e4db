"""Evaluate the EgoMAN predictor on the held-out split: the paper's Table 1, the kitchen's
multi-intent test, and simulated rollouts through `snap` and `rigid` retargeting.

    python sim_eval/evaluate_predictor.py --records out/training_records [--checkpoint PATH]
        [--parts table,kitchen,rollouts] [--samples 10] [--table-flow-steps 50] [--flow-steps 150]
        [--seeds 10] [--out out/predictor_eval.json]

table     ADE/FDE/DTW/Rot best-of-K (K = 1, 5, 10) and Contact/Traj on records_test.pkl for the
          static baseline (the last observed pose held), FM-base (the motion expert without
          waypoint tokens) and the full model (egoman-format.md §3). The table's flow uses
          --table-flow-steps Euler steps (50, as the official motion-pretraining validation;
          the paper's inference uses 150) to keep it within minutes on a CPU.
kitchen   for held-out kitchen seeds (seed % 5 == 0): one observation per scene (the image, and
          the past motion with both hands at rest), predicted once per object's intent; count
          the seeds on which the acting wrist's predicted CONTACT (and the tool point it
          implies) is nearer the intended object's grasp site than any other object's.
rollouts  for each task (--tasks; `kitchen` runs each of its five objects) and held-out seed:
          predict from the scene's ego image and
          the person's past motion, retarget (snap: the nearest known grasp site anchors the
          contact; rigid: the prediction alone places it), plan, choose the sample by planning
          feasibility only (--sample best), roll out, count successes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from egoman_robot.egoman.records import read_records
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.dataset import encode_records
from egoman_robot.predictor.layouts import fm_to_positions_rotations
from egoman_robot.predictor.metrics import print_table, summarize, summarize_waypoints, trajectory_metrics, waypoint_metrics
from egoman_robot.predictor.predict import Predictor
from egoman_robot.predictor.sampling import SamplingConfig

PARTS = ("table", "kitchen", "rollouts")
ROLLOUT_TASKS = ("open-cabinet", "open-drawer", "close-laptop", "open-fridge", "pick-bottle")
METHODS = {"Static": "static", "FM-base": "fm-base", "EgoMAN (ours, small)": "full"}


def test_seeds(n: int) -> list[int]:
    """The first n held-out scene seeds (seed % 5 == 0, the records' test split)."""
    return [5 * i for i in range(n)]


def table(predictor: Predictor, records_dir: Path, samples: int, flow_steps: int, batch_size: int = 16,
          max_records: int | None = None, log=print) -> dict:
    records = read_records(records_dir / "records_test.pkl", image_root=records_dir, split="test")
    if max_records:
        records = records[:max_records]
    data = encode_records(records, predictor.image_size, predictor.text)
    rows, seconds = {}, {}
    for method, variant in METHODS.items():
        t0 = time.perf_counter()
        traj, wps = [], []
        g = torch.Generator().manual_seed(0)
        for start in range(0, len(records), batch_size):
            idx = list(range(start, min(start + batch_size, len(records))))
            tokens, futures = predictor.model.trajectories(data.batch(idx), variant, samples, flow_steps, g)
            pos, rot = fm_to_positions_rotations(futures)
            for j, i in enumerate(idx):
                rec = records[i]
                traj.append(trajectory_metrics(pos[j], rot[j], rec.future_pos, rec.future_rot))
                if variant == "full":
                    w = tokens.waypoints[j].numpy()
                    wps.append(waypoint_metrics(rec.intent, w[1, 1:7].reshape(2, 3), w[2, 1:7].reshape(2, 3),
                                                rec.waypoints["contact"].pos_cam, rec.future_pos))
            log(f"  {method}: {idx[-1] + 1}/{len(records)} records", end="\r")
        rows[method] = {**summarize(traj), **(summarize_waypoints(wps) if wps else {})}
        seconds[method] = time.perf_counter() - t0
        log(f"  {method}: {len(records)} records in {seconds[method]:.0f} s" + " " * 20)
    log(f"\nTable 1 layout, held-out split ({len(records)} records, {len({r.seed for r in records})} scene seeds; "
        f"K samples, {flow_steps} flow steps):")
    text = print_table(rows)
    return {"rows": {m: {str(k): v for k, v in r.items()} for m, r in rows.items()}, "text": text,
            "records": len(records), "flow_steps": flow_steps, "seconds": seconds}


def kitchen(predictor: Predictor, seeds: list[int], samples: int, flow_steps: int, log=print) -> dict:
    from egoman_robot.compose.episodes import arm_for_hand
    from egoman_robot.compose.scene_prediction import person_view_task, scene_input
    from egoman_robot.predictor.predict import with_hand
    from egoman_robot.retarget.snap import predicted_contact_point, predicted_contact_wrist, snap_to_site
    from egoman_robot.robots.registry import load_robot

    task = person_view_task("kitchen")
    robot = load_robot(task.info.robot)
    per_target = {t: {"seeds": 0, "nearest_by_wrist": 0, "nearest_by_tool": 0, "distances": []} for t in task.info.targets}
    try:
        for seed in seeds:
            # One observation per scene: the same image and the same past motion (both hands at rest)
            # for all five intents, as in the paper's multi-intent result; only the intent differs.
            task.set_target(task.info.targets[0])
            shared = scene_input(task, seed, task.info.intents[0])
            sites = task.grasp_sites()
            cal = task.ego_calibration()
            for target in task.info.targets:
                task.set_target(target)
                hand = task.interaction().hand
                q = replace(shared, intent=with_hand(task.info.intents[0], hand))
                pred = predictor.predict([q], samples, flow_steps, seed)[0]
                wrist = predicted_contact_wrist(pred, hand, cal)[0]
                tool = predicted_contact_point(pred, hand, cal, arm_for_hand(robot, hand).hand_to_tool)
                by_wrist, by_tool = snap_to_site(wrist, sites), snap_to_site(tool, sites)
                r = per_target[target]
                r["seeds"] += 1
                r["nearest_by_wrist"] += by_wrist.site == target
                r["nearest_by_tool"] += by_tool.site == target
                r["distances"].append(by_tool.distances[target])
                log(f"  kitchen seed {seed} '{q.intent}': nearest by wrist {by_wrist.site}, by tool point "
                    f"{by_tool.site} ({100 * by_tool.distances[target]:.1f} cm from the intended site)")
    finally:
        task.close()
    for r in per_target.values():
        r["tool_distance_mean_m"] = float(np.mean(r.pop("distances")))
    log("\nKitchen, held-out seeds: predicted CONTACT nearest the intended object's grasp site")
    log(f"{'target':16s} {'wrist':>8s} {'tool pt':>8s} {'dist cm':>8s}")
    for target, r in per_target.items():
        log(f"{target:16s} {r['nearest_by_wrist']:>5d}/{r['seeds']:<2d} {r['nearest_by_tool']:>5d}/{r['seeds']:<2d} "
            f"{100 * r['tool_distance_mean_m']:8.1f}")
    return per_target


def rollouts(predictor: Predictor, tasks: list[str], seeds: list[int], samples: int, flow_steps: int,
             modes: tuple[str, ...] = ("snap", "rigid"), log=print) -> dict:
    from egoman_robot.compose.episodes import EpisodeConfig, run_episode
    from egoman_robot.compose.scene_prediction import person_view_task, predict_in_scene

    results: dict[str, dict] = {}
    for name in tasks:
        task = person_view_task(name)
        targets = task.info.targets or (None,)  # the kitchen: every object in turn, snap among all five
        try:
            for target in targets:
                if target is not None:
                    task.set_target(target)
                key = name if target is None else f"{name}:{target}"
                results[key] = {m: {"success": 0, "episodes": 0, "failures": []} for m in modes}
                for seed in seeds:
                    pred = predict_in_scene(predictor, task, seed, sampling=SamplingConfig(samples, flow_steps)).prediction
                    for mode in modes:
                        t0 = time.perf_counter()
                        try:
                            ep = run_episode(task, seed, EpisodeConfig(mode=mode, samples=samples), prediction=pred)
                            ok, why = ep.rollout.success, f"progress {ep.rollout.progress:.2f}"
                        except EgomanError as e:
                            ok, why = False, str(e)[:120]
                        r = results[key][mode]
                        r["episodes"] += 1
                        r["success"] += int(ok)
                        if not ok:
                            r["failures"].append({"seed": seed, "why": why})
                        log(f"  {key} seed {seed} {mode}: {'success' if ok else 'failure'} {why} "
                            f"({time.perf_counter() - t0:.1f} s)")
        finally:
            task.close()
    log("\nRollouts on held-out seeds (predicted by the shipped model, sample chosen by planning feasibility):")
    log(f"{'task':26s} " + " ".join(f"{m:>8s}" for m in modes))
    for name, r in results.items():
        log(f"{name:26s} " + " ".join(f"{r[m]['success']:>5d}/{r[m]['episodes']:<2d}" for m in modes))
    return results


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--records", type=Path, help="records folder (with records_test.pkl) for the table")
    p.add_argument("--checkpoint", type=Path, help="predictor.pt (default: the shipped checkpoint)")
    p.add_argument("--parts", default=",".join(PARTS))
    p.add_argument("--samples", type=int, default=SamplingConfig.samples)
    p.add_argument("--table-flow-steps", type=int, default=50)
    p.add_argument("--flow-steps", type=int, default=SamplingConfig.flow_steps)
    p.add_argument("--max-records", type=int, default=None)
    p.add_argument("--seeds", type=int, default=10, help="held-out seeds (0, 5, 10, ...) for kitchen and rollouts")
    p.add_argument("--tasks", default=",".join(ROLLOUT_TASKS))
    p.add_argument("--out", type=Path, default=Path("out/predictor_eval.json"))
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    parts = [s for s in args.parts.split(",") if s]
    t0 = time.perf_counter()
    try:
        unknown = [s for s in parts if s not in PARTS]
        if unknown:
            raise EgomanError(f"unknown part {unknown[0]!r}; parts: {', '.join(PARTS)}")
        predictor = Predictor.load(args.checkpoint)
        report: dict = {"checkpoint": predictor.source, "samples": args.samples}
        seeds = test_seeds(args.seeds)
        if "table" in parts:
            if args.records is None:
                raise EgomanError("the table needs --records (a folder with records_test.pkl)")
            report["table"] = table(predictor, args.records, args.samples, args.table_flow_steps,
                                    max_records=args.max_records)
        if "kitchen" in parts:
            report["kitchen"] = kitchen(predictor, seeds, args.samples, args.flow_steps)
        if "rollouts" in parts:
            report["rollouts"] = rollouts(predictor, [t for t in args.tasks.split(",") if t], seeds, args.samples,
                                          args.flow_steps)
    except EgomanError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    report["seconds"] = round(time.perf_counter() - t0, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2, default=str) + "\n")
    print(f"\nwrote {args.out} ({report['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
