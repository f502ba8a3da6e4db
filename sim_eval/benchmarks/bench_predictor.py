"""Cost of one K=10 prediction on this CPU: the reasoning pass, the flow sampling at N Euler
steps, for the shipped small model and a paper-sized motion expert (768 wide, 6+6 layers,
random weights; sampling cost does not depend on the weights), plus the static baseline.

    python sim_eval/benchmarks/bench_predictor.py [--checkpoint PATH] [--steps 150] [--repeats 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from egoman_robot.predictor.sampling import SamplingConfig
from egoman_robot.predictor.motion_expert import MotionExpert, sample
from egoman_robot.predictor.config import MotionExpertConfig
from egoman_robot.predictor.predict import Predictor, PredictorInput, make_batch


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--steps", type=int, default=SamplingConfig.flow_steps)
    p.add_argument("--samples", type=int, default=SamplingConfig.samples)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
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
    rows = {"reasoning pass (small backbone)": reason_s}
    for variant in ("static", "fm-base", "full"):
        rows[f"{variant}: whole prediction"] = _best(
            lambda: m.trajectories(batch, variant, args.samples, args.steps), args.repeats)
    small_s = _best(lambda: sample(m.motion, num_samples=args.samples, steps=args.steps, **cond), args.repeats)
    rows[f"small motion expert: sampling ({sum(p.numel() for p in m.motion.parameters()) / 1e6:.2f} M params)"] = small_s
    paper = MotionExpert(MotionExpertConfig.paper(image_dim=out.image_feature.shape[1], act_emb_dim=384)).eval()
    paper_steps = max(1, args.steps // 10)
    with torch.no_grad():
        t = _best(lambda: sample(paper, num_samples=args.samples, steps=paper_steps, **cond), 1)
    paper_s = t * args.steps / paper_steps
    rows[f"paper motion expert: sampling ({sum(p.numel() for p in paper.parameters()) / 1e6:.1f} M params, "
         f"extrapolated from {paper_steps} steps)"] = paper_s
    print(f"K={args.samples}, N={args.steps} Euler steps, {args.threads} thread(s), best of {args.repeats}:")
    for name, s in rows.items():
        print(f"  {name:80s} {s * 1000:9.1f} ms")
    print(f"  paper / small sampling cost: {paper_s / small_s:.1f}x;  per Euler step (small): "
          f"{1000 * small_s / args.steps:.2f} ms for {args.samples} trajectories")


if __name__ == "__main__":
    main()
