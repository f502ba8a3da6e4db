"""Flow solvers against the official 150-step Euler: trajectory quality on the held-out split and
the cost of one K = 10 prediction on one thread.

    python sim_eval/compare_solvers.py --records out/records [--checkpoint PATH]
        [--configs euler:150,euler:20,midpoint:10,heun:10,rk4:5,...] [--every N] [--out sim_eval/results/solvers.json]

For each SOLVER:STEPS: ADE/FDE/DTW/Rot best-of-K (K = 1, 5, 10) of the full model on
records_test.pkl, every configuration from the same initial noise (one generator seed, drawn in
the same order), so differences are the solver's alone; the relative change of ADE@10 and FDE@10
against the first configuration (the reference); and the median wall time of one K = 10
prediction from a scene (reasoning and sampling, one thread). Results are written after each
configuration and a rerun skips those already there.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from egoman_robot.atomic_write import atomic_write
from egoman_robot.egoman.records import read_records
from egoman_robot.predictor.dataset import encode_records
from egoman_robot.predictor.layouts import fm_to_positions_rotations
from egoman_robot.predictor.metrics import summarize, trajectory_metrics
from egoman_robot.predictor.predict import Predictor
from egoman_robot.predictor.sampling import EVALUATIONS_PER_STEP, SOLVERS, SamplingConfig, Solver

DEFAULT_CONFIGS = ("euler:150,euler:50,euler:20,euler:10,midpoint:5,midpoint:10,midpoint:20,heun:5,heun:10,heun:20,"
                   "rk4:3,rk4:5,rk4:8")
TOLERANCE = 0.02  # the bar: ADE@10 and FDE@10 at most 2% worse than the reference (lower is better)


def _configs(text: str) -> list[tuple[Solver, int]]:
    out = []
    for item in text.split(","):
        solver, _, steps = item.partition(":")
        if solver not in SOLVERS or not steps.isdigit():
            raise SystemExit(f"--configs: expected SOLVER:STEPS with a solver in {', '.join(SOLVERS)}, not {item!r}")
        out.append((solver, int(steps)))  # type: ignore[arg-type]
    return out


def quality(predictor: Predictor, records, data, solver: Solver, steps: int, batch_size: int) -> dict:
    generator = torch.Generator().manual_seed(0)  # the same initial noise for every configuration
    metrics = []
    for start in range(0, len(records), batch_size):
        idx = list(range(start, min(start + batch_size, len(records))))
        _, futures = predictor.model.trajectories(data.batch(idx), "full", SamplingConfig.samples, steps, generator,
                                                  solver)
        pos, rot = fm_to_positions_rotations(futures)
        metrics += [trajectory_metrics(pos[j], rot[j], records[i].future_pos, records[i].future_rot)
                    for j, i in enumerate(idx)]
    return {str(k): v for k, v in summarize(metrics).items()}


def latency(predictor: Predictor, query, solver: Solver, steps: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        predictor.predict([query], SamplingConfig.samples, steps, 0, solver=solver)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _one_query():
    """What the predictor sees in one scene (open-drawer, seed 0), for the timing."""
    from egoman_robot.compose.scene_prediction import person_view_task, scene_input

    task = person_view_task("open-drawer")
    try:
        return scene_input(task, 0, task.info.intents[0])
    finally:
        task.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--records", type=Path, required=True)
    p.add_argument("--checkpoint", type=Path)
    p.add_argument("--configs", default=DEFAULT_CONFIGS)
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--repeats", type=int, default=5, help="timed predictions per configuration")
    p.add_argument("--every", type=int, default=1, help="use every N-th test record (all tasks and seeds stay in)")
    p.add_argument("--out", type=Path, default=Path("sim_eval/results/solvers.json"))
    args = p.parse_args()
    torch.set_num_threads(1)
    predictor = Predictor.load(args.checkpoint)
    records = read_records(args.records / "records_test.pkl", image_root=args.records, split="test")[::args.every]
    data = encode_records(records, predictor.image_size, predictor.text)
    query = _one_query()
    results = json.loads(args.out.read_text()) if args.out.is_file() else {"records": len(records), "every": args.every,
                                                                            "rows": {}}
    if (results["records"], results.get("every")) != (len(records), args.every):
        raise SystemExit(f"{args.out} holds results on {results['records']} records (every {results.get('every')}): "
                         "choose another --out")
    configs = _configs(args.configs)
    for solver, steps in configs:
        name = f"{solver}:{steps}"
        if name in results["rows"]:
            continue
        t0 = time.perf_counter()
        row = {"solver": solver, "steps": steps, "evaluations": steps * EVALUATIONS_PER_STEP[solver],
               "metrics": quality(predictor, records, data, solver, steps, args.batch_size)}
        row["table_s"] = time.perf_counter() - t0
        row["k10_prediction_s"] = latency(predictor, query, solver, steps, args.repeats)
        results["rows"][name] = row
        print(f"{name:12s} {row['evaluations']:4d} evaluations: ADE@10 {row['metrics']['10']['ADE']:.4f} "
              f"FDE@10 {row['metrics']['10']['FDE']:.4f}; K=10 prediction {row['k10_prediction_s']:.2f} s "
              f"({row['table_s']:.0f} s for {len(records)} records)", flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(args.out) as fh:
            fh.write((json.dumps(results, indent=1) + "\n").encode())
    reference = results["rows"][f"{configs[0][0]}:{configs[0][1]}"]
    print(f"\nagainst {configs[0][0]}:{configs[0][1]} (held-out split, {results['records']} records, K = 10):")
    print(f"{'config':12s} {'evals':>5s} {'ADE@10':>8s} {'FDE@10':>8s} {'dADE':>7s} {'dFDE':>7s} {'K=10 s':>7s} "
          "at most 2% worse")
    for name, row in results["rows"].items():
        m, r = row["metrics"]["10"], reference["metrics"]["10"]
        d_ade, d_fde = m["ADE"] / r["ADE"] - 1, m["FDE"] / r["FDE"] - 1
        print(f"{name:12s} {row['evaluations']:5d} {m['ADE']:8.4f} {m['FDE']:8.4f} {100 * d_ade:+6.1f}% {100 * d_fde:+6.1f}% "
              f"{row['k10_prediction_s']:7.2f} {'yes' if d_ade <= TOLERANCE and d_fde <= TOLERANCE else 'no'}")


if __name__ == "__main__":
    main()
