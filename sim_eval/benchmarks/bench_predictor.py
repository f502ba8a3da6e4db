"""Cost of one K=10 prediction on this CPU: the reasoning pass, the flow sampling with the
default solver and steps beside the official sampler (150 Euler steps) measured in the same run,
for the shipped small model and a paper-sized motion expert (768 wide, 6+6 layers, random
weights; sampling cost does not depend on the weights), plus the static baseline; and loading
the checkpoint in a fresh process (its checks and build within the element budget) beside the
earlier check that built a meta-device skeleton first (its kernels import torch._dynamo and sympy),
alternately in separate processes. Writes the figures as JSON.

    python sim_eval/benchmarks/bench_predictor.py [--checkpoint PATH] [--steps N] [--solver S] [--repeats 3]
        [--threads 1] [--out sim_eval/results/bench_predictor.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from egoman_robot.atomic_write import atomic_write
from egoman_robot.predictor.config import MotionExpertConfig
from egoman_robot.predictor.motion_expert import MotionExpert, sample
from egoman_robot.predictor.predict import Predictor, PredictorInput, make_batch
from egoman_robot.predictor.sampling import EVALUATIONS_PER_STEP, OFFICIAL_FLOW_STEPS, SOLVERS, SamplingConfig


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


# A fresh process loads the checkpoint (argv[1]) and prints the seconds; with argv[2] == "meta", a
# meta-device skeleton of its configuration is built first, as the check before the element budget did.
_LOAD = """
import sys, time, torch
from egoman_robot.predictor.checkpoint import load_predictor
from egoman_robot.predictor.config import PredictorConfig
from egoman_robot.predictor.model import EgomanModel
torch.set_num_threads(1)
start = time.perf_counter()
if sys.argv[2] == "meta":
    with torch.device("meta"):
        EgomanModel(PredictorConfig.from_dict(torch.load(sys.argv[1], weights_only=True)["config"]))
load_predictor(sys.argv[1])
print(time.perf_counter() - start)
"""


def load_seconds(checkpoint: str, repeats: int) -> tuple[float, float]:
    """Best of `repeats` fresh-process loads: (today's, with the meta-device skeleton first), alternately."""
    times: dict[str, list[float]] = {"budget": [], "meta": []}
    for _ in range(repeats):
        for how in times:
            out = subprocess.run([sys.executable, "-c", _LOAD, checkpoint, how], check=True, capture_output=True, text=True)
            times[how].append(float(out.stdout.strip().splitlines()[-1]))
    return min(times["budget"]), min(times["meta"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--steps", type=int, default=SamplingConfig.flow_steps)
    p.add_argument("--samples", type=int, default=SamplingConfig.samples)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--solver", default=SamplingConfig.solver, choices=SOLVERS)
    p.add_argument("--out", type=Path, default=Path("sim_eval/results/bench_predictor.json"))
    args = p.parse_args()
    official = ("euler", OFFICIAL_FLOW_STEPS)  # the paper's sampler: the baseline
    torch.set_num_threads(args.threads)
    predictor = Predictor.load(args.checkpoint)
    rgb = np.random.default_rng(0).integers(0, 255, (224, 224, 3), dtype=np.uint8)
    query = PredictorInput(rgb, "open cabinet with right hand")
    batch = make_batch([query], predictor.image_size, predictor.text)  # MiniLM loads here, not in the timings
    m = predictor.model
    with torch.no_grad():
        reason_s = _best(lambda: m.reasoning(batch), args.repeats)
        tokens, out = m.reasoning(batch)
        cond = m.motion_condition(tokens, out.image_feature, batch["past"])
    load_s, meta_load_s = load_seconds(str(predictor.source), args.repeats)
    rows = {"load the checkpoint, a fresh process": load_s,
            "load the checkpoint, a fresh process, meta-device skeleton first (baseline)": meta_load_s,
            "reasoning pass (small backbone)": reason_s}
    for variant in ("static", "fm-base", "full"):
        rows[f"{variant}: whole prediction"] = _best(
            lambda v=variant: m.trajectories(batch, v, args.samples, args.steps, solver=args.solver), args.repeats)
    rows[f"full: whole prediction, the official {official[1]} {official[0]} steps (baseline)"] = _best(
        lambda: m.trajectories(batch, "full", args.samples, official[1], solver=official[0]), args.repeats)
    small_s = _best(lambda: sample(m.motion, num_samples=args.samples, steps=args.steps, solver=args.solver, **cond),
                    args.repeats)
    rows[f"small motion expert: sampling ({sum(p.numel() for p in m.motion.parameters()) / 1e6:.2f} M params)"] = small_s
    paper = MotionExpert(MotionExpertConfig.paper(image_dim=out.image_feature.shape[1], act_emb_dim=384)).eval()
    paper_steps = max(1, args.steps // 10)
    with torch.no_grad():
        t = _best(lambda: sample(paper, num_samples=args.samples, steps=paper_steps, **cond), 1)
    evaluations = args.steps * EVALUATIONS_PER_STEP[args.solver]
    paper_s = t * evaluations / paper_steps
    rows[f"paper motion expert: sampling ({sum(p.numel() for p in paper.parameters()) / 1e6:.1f} M params, "
         f"extrapolated from {paper_steps} steps)"] = paper_s
    print(f"K={args.samples}, {args.steps} {args.solver} steps ({evaluations} network evaluations), "
          f"{args.threads} thread(s), best of {args.repeats}:")
    for name, s in rows.items():
        print(f"  {name:80s} {s * 1000:9.1f} ms")
    baseline = rows[f"full: whole prediction, the official {official[1]} {official[0]} steps (baseline)"]
    print(f"  loading: the meta-device skeleton's check / today's: {meta_load_s / load_s:.1f}x")
    speedup = baseline / rows["full: whole prediction"]
    print(f"  the official sampler / this one: {speedup:.1f}x;  paper / small sampling cost: {paper_s / small_s:.1f}x;  "
          f"per network evaluation (small): {1000 * small_s / evaluations:.2f} ms for {args.samples} trajectories")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out) as fh:
        fh.write((json.dumps({"samples": args.samples, "solver": args.solver, "steps": args.steps,
                              "threads": args.threads, "seconds": rows, "speedup_over_official": speedup},
                             indent=1) + "\n").encode())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
