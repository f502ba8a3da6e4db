"""Where a trained policy (low-dimensional or vision) pushes: per control step of its episodes, the largest
robot contact force and the two geoms that make it, the task's progress, the gripper, and how far
the grasp site is from the tool centre point. For policies that succeed by the task rule but fail
the contact-force limit.

    python sim_eval/policy_forces.py --policy out/data_scaling/.../n100/policy --seeds 5000,5001
        [--inference FIELD=JSON ...] [--out out/policy_forces]

Writes OUT/forces.json (per seed: the steps' series, the peak and the geom pair of every step
above the limit) and OUT/forces.png (force, progress and grasp distance against time per seed).
MuJoCo tasks only (the geom names come from the task's model).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `policies` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np

from egoman_robot.atomic_write import atomic_path
from egoman_robot.errors import exit_code
from egoman_robot.export.settings import DEFAULT_MAX_CONTACT_N
from egoman_robot.output_paths import check_paths
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES

GRASP_IN_TOOL = ENVIRONMENT_STATE_NAMES.index("grasp_in_tool_x")


def strongest_contact(task, robot_geom: np.ndarray) -> tuple[float, str]:
    """(N, "geom1 / geom2") of the largest normal force between a robot geom (robot_geom: a mask
    over the model's geoms) and anything else in the current state."""
    m, d = task.model, task.data
    force, best, pair = np.zeros(6), 0.0, ""
    for i in range(d.ncon):
        g1, g2 = int(d.contact.geom[i][0]), int(d.contact.geom[i][1])
        if robot_geom[g1] == robot_geom[g2]:
            continue
        mujoco.mj_contactForce(m, d, i, force)
        if force[0] > best:
            best, pair = float(force[0]), f"{m.geom(g1).name or g1} / {m.geom(g2).name or g2}"
    return best, pair


def trace_episode(env, loaded, seed: int, stride: int, cameras: tuple[str, ...] = ()) -> dict:
    from policies.evaluate_policy import run_policy_episode

    policy, preprocessor, postprocessor = loaded
    task = env.unwrapped.task
    robot_geom = task.subtree_geoms("base")  # the arm's root body
    series: dict[str, list] = {"t": [], "force_n": [], "progress": [], "gripper": [], "grasp_distance_m": [],
                               "pair": []}

    def record(obs, info) -> None:
        series["t"].append(round(info["sim_time"], 3))
        series["force_n"].append(round(task.step_contact_force(), 2))
        series["progress"].append(round(info["progress"], 4))
        series["gripper"].append(round(float(obs["gripper"][0]), 3))
        # from the task's whole layout: the policy may observe another (the env serves its dataset's names)
        in_tool = task.environment_state()[GRASP_IN_TOOL:GRASP_IN_TOOL + 3]
        series["grasp_distance_m"].append(round(float(np.linalg.norm(in_tool)), 4))
        series["pair"].append(strongest_contact(task, robot_geom)[1] if task.step_contact_force() > 1.0 else "")

    result = run_policy_episode(env, policy, preprocessor, postprocessor, cameras, seed, stride, on_step=record)
    return {**result, "series": series}


def plot(episodes: list[dict], limit: float, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0 * len(episodes), 3.4))
    for i, episode in enumerate(episodes):
        s = episode["series"]
        ax = fig.add_subplot(1, len(episodes), i + 1)
        ax.plot(s["t"], s["force_n"], color="#d62728", lw=0.8, label="contact force (N)")
        ax.axhline(limit, color="#d62728", ls=":", lw=0.8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("N")
        other = ax.twinx()
        other.plot(s["t"], s["progress"], color="#1f77b4", label="progress")
        other.plot(s["t"], np.asarray(s["grasp_distance_m"]) * 10, color="#2ca02c", label="grasp distance (dm)")
        other.plot(s["t"], s["gripper"], color="#7f7f7f", ls="--", label="gripper closed")
        ax.set_title(f"seed {episode['seed']}: {'success' if episode['success'] else 'failure'}, "
                     f"peak {episode['peak_contact_force_n']} N", fontsize=8)
        if i == 0:
            lines = ax.get_lines()[:1] + other.get_lines()
            ax.legend(lines, [line.get_label() for line in lines], fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"must be comma-separated seeds >= 0, not {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True)
    p.add_argument("--seeds", required=True, type=_seeds, help="comma-separated evaluation seeds")
    p.add_argument("--max-contact-n", type=float, default=DEFAULT_MAX_CONTACT_N)
    p.add_argument("--inference", action="append", default=[], metavar="FIELD=JSON",
                   help="the policy's inference settings, as evaluate_policy.py --inference")
    p.add_argument("--out", type=Path, default=Path("out/policy_forces"))
    args = p.parse_args(argv)
    import torch

    from egoman_robot.compose.recording import stride_for
    from policies.common import dataset_info, make_env, parse_fields
    from policies.evaluate_policy import load_policy, policy_cameras

    torch.set_num_threads(1)
    check_paths({"--out": (args.out, "folder")})  # before the episodes, not after them
    start = time.perf_counter()
    policy, preprocessor, postprocessor, summary = load_policy(args.policy, parse_fields(args.inference, "--inference"))
    info = dataset_info(summary["dataset"])
    cameras = policy_cameras(policy)
    env = make_env(info, cameras, max(8.0, 1.5 * info.longest_episode_s))
    stride = stride_for(info.fps, env.unwrapped.task.control_dt)
    episodes = []
    try:
        for seed in args.seeds:
            e = trace_episode(env, (policy, preprocessor, postprocessor), seed, stride, cameras)
            s = e["series"]
            over = Counter(pair for pair, f in zip(s["pair"], s["force_n"]) if f > args.max_contact_n)
            e["pairs_over_limit"] = dict(over.most_common())
            peak = int(np.argmax(s["force_n"]))
            print(f"seed {seed}: {'success' if e['success'] else 'failure'}, progress {e['progress']}, peak "
                  f"{s['force_n'][peak]} N at {s['t'][peak]} s ({s['pair'][peak]}; progress {s['progress'][peak]}, "
                  f"gripper {s['gripper'][peak]}, grasp {s['grasp_distance_m'][peak] * 100:.1f} cm); "
                  f"steps over {args.max_contact_n:g} N: {sum(over.values())}", flush=True)
            episodes.append(e)
    finally:
        env.close()
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out / "forces.json") as tmp:
        tmp.write_text(json.dumps({"policy": args.policy, "max_contact_n": args.max_contact_n,
                                   "episodes": episodes}))
    with atomic_path(args.out / "forces.png") as tmp:
        plot(episodes, args.max_contact_n, tmp)
    print(f"wrote {args.out / 'forces.json'} and {args.out / 'forces.png'}; {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code("policy_forces.py", main))
