"""Evaluate a policy trained by policies/train_policy.py in the simulator, next to the
plan-following baseline, on scenes the dataset never saw.

    python policies/evaluate_policy.py --policy out/laptop_policy --episodes 10

The policy runs in an EgomanTaskEnv of the dataset's task, rendered as the export rendered it.
It is queried at the dataset's rate (every `stride` = 100 Hz / fps control steps) with the
current state and camera images; the joint target then moves linearly from the previous action
to the new one over the next `stride` control steps, as the dataset's actions were recorded
(egoman_robot/export/frames.py). The baseline executes the export's own pipeline (prediction ->
retargeted plan -> rollout, `generate_episode` with the dataset's settings) on the same seeds:
the success of following the plans, without learning. Seeds: `--episodes` seeds from
`--first-seed` (1000) on, skipping any the dataset's export attempted.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `policies` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import torch

from egoman_robot.cli.options.export import contact_limit, limit_text
from egoman_robot.compose.recording import DEFAULT_MAX_CONTACT_N
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import check_paths
from policies.common import (
    IMAGE_PREFIX,
    dataset_info,
    held_out_seeds,
    make_env,
    observation_batch,
    parse_fields,
    run_script,
)
from policies.common import TRAIN_SUMMARY as SUMMARY

RESULT = "eval.json"
# Policy config fields that change how trained weights act, not the weights (load_policy's `inference`).
_ACT_INFERENCE = frozenset({"n_action_steps", "temporal_ensemble_coeff"})  # lerobot's ACT and egoman_act alike
INFERENCE_FIELDS = {"act": _ACT_INFERENCE, "egoman_act": _ACT_INFERENCE,
                    "diffusion": frozenset({"n_action_steps", "num_inference_steps"})}


@dataclass
class EvalConfig:
    policy: str  # the folder train_policy.py wrote
    dataset: str | None = None  # default: the dataset the policy was trained on (train_summary.json)
    episodes: int = 10
    first_seed: int = 1000
    seeds: tuple[int, ...] | None = None  # explicit seeds (overrides episodes / first_seed)
    max_episode_s: float | None = None  # default 1.5 x the dataset's longest episode, at least 8 s
    max_steps: int | None = None  # cap on control steps per episode (tests)
    baseline: bool = True
    # Also count as a failure an episode whose peak robot contact force exceeds it (N); None: the task rule alone.
    max_contact_n: float | None = DEFAULT_MAX_CONTACT_N
    video: str | None = None  # an mp4 of the first policy episode
    inference: dict = field(default_factory=dict)  # load_policy's inference settings (INFERENCE_FIELDS)
    # The compliant rollouts' force guard under the policy too (policies.common.make_env). Off by
    # default: on open-fridge it changed little (N = 300 ACT: 10/20 with it, 11/20 without).
    force_guard: bool = False
    out: str | None = None  # eval.json; default POLICY/eval.json
    threads: int = 1
    progress: bool = True


def check_inference(policy_type: str, inference: dict) -> None:
    """Refuse fields that are not inference settings of this policy type (INFERENCE_FIELDS)."""
    allowed = INFERENCE_FIELDS.get(policy_type, set())
    unknown = sorted(set(inference) - allowed)
    if unknown:
        raise EgomanError(f"{', '.join(unknown)}: not an inference setting of a {policy_type} policy "
                          f"(those are {', '.join(sorted(allowed))})")


def load_policy(folder: str | Path, inference: dict | None = None):
    """(policy in eval mode, preprocessor, postprocessor, train summary or {}). `inference`: policy
    config fields that only change how the trained weights act (ACT's n_action_steps and
    temporal_ensemble_coeff, diffusion's n_action_steps and num_inference_steps)."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    import egoman_robot.lerobot_policies  # noqa: F401  (registers our policy types with lerobot)

    folder = Path(folder)
    if not (folder / "config.json").is_file():  # lerobot would take the path for a Hub repo id
        raise EgomanError(f"{folder} holds no policy (no config.json from train_policy.py)")
    cfg = PreTrainedConfig.from_pretrained(folder)
    check_inference(cfg.type, inference or {})
    try:
        cfg = replace(cfg, **(inference or {}))  # the config's own checks of the combination
    except (ValueError, NotImplementedError) as exc:  # lerobot's configs raise both for bad combinations
        raise EgomanError(f"inference settings {inference}: {exc}") from None
    cfg.device = "cpu"
    policy = get_policy_class(cfg.type).from_pretrained(folder, config=cfg, strict=True)  # every tensor, as saved
    policy.eval()
    preprocessor, postprocessor = make_pre_post_processors(
        cfg, pretrained_path=str(folder), preprocessor_overrides={"device_processor": {"device": "cpu"}})
    summary_path = folder / SUMMARY
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return policy, preprocessor, postprocessor, summary


def policy_cameras(policy) -> tuple[str, ...]:
    return tuple(k[len(IMAGE_PREFIX):] for k in policy.config.image_features)


def run_policy_episode(env, policy, preprocessor, postprocessor, cameras: tuple[str, ...], seed: int, stride: int,
                       target: str | None = None, max_steps: int | None = None, frames: list | None = None,
                       on_step: Callable[[dict, dict], None] | None = None) -> dict:
    """One episode; the policy acts every `stride` control steps, targets interpolated in between.
    on_step(observation, info) is called after every control step (diagnostics)."""
    task = env.unwrapped.task
    if target is not None:
        task.set_target(target)
    start = time.perf_counter()
    torch.manual_seed(seed)  # the diffusion policy's sampling noise: the same episode on every run
    policy.reset()
    obs, info = env.reset(seed=seed)
    h, w = env.unwrapped.image_size
    low, high = env.action_space.low, env.action_space.high
    previous = np.concatenate([obs["qpos"], obs["gripper"]])
    steps, queries, policy_s = 0, 0, 0.0
    terminated = truncated = False
    limit = max_steps if max_steps is not None else env.unwrapped.max_steps
    reads_object_state = policy.config.env_state_feature is not None  # a low-dimensional policy
    while not (terminated or truncated) and steps < limit:
        # The env renders no cameras itself (it would at every control step); the images come from
        # the same task.render call the env and the export's rollout use, only when the policy looks.
        obs = {**obs, "images": {c: task.render(c, w, h) for c in cameras}}
        if frames is not None:
            frames.append(env.render())
        t0 = time.perf_counter()
        with torch.inference_mode():
            batch = preprocessor(observation_batch(obs, cameras, info["intent"], reads_object_state))
            action = postprocessor(policy.select_action(batch))
        policy_s += time.perf_counter() - t0
        queries += 1
        action = np.clip(action.squeeze(0).cpu().numpy().astype(np.float64), low, high)
        for i in range(1, stride + 1):
            obs, _, terminated, truncated, info = env.step(previous + (action - previous) * (i / stride))
            steps += 1
            if on_step is not None:
                on_step(obs, info)
            if terminated or truncated or steps >= limit:
                break
        previous = action
    return {"seed": seed, "target": target, "success": bool(info["success"]), "progress": round(info["progress"], 4),
            "peak_contact_force_n": round(float(task.peak_contact_force()), 1), "control_steps": steps,
            "policy_queries": queries, "sim_s": round(info["sim_time"], 3),
            "capped": bool(not (terminated or truncated)), "policy_s": round(policy_s, 3),
            "wall_s": round(time.perf_counter() - start, 3)}


def run_baseline_episode(settings, seed: int, index: int, target: str | None) -> dict:
    """The export's pipeline on one scene, without cameras: did executing the plan succeed?"""
    from egoman_robot.export.generate import generate_episode
    from egoman_robot.export.settings import EpisodeSpec

    start = time.perf_counter()
    result = generate_episode(replace(settings, cameras=()), EpisodeSpec(attempt=index, seed=seed, target=target))
    return {"seed": seed, "target": target, "success": bool(result.success), "reason": result.reason,
            "progress": round(result.progress, 4),
            "peak_contact_force_n": round(result.peak_contact_force_n, 1), "wall_s": round(time.perf_counter() - start, 3)}


def _progress_bar(config: EvalConfig, episodes: int):
    if not config.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=episodes, desc="eval", unit="episode", dynamic_ncols=True)


def _policy_episodes(config: EvalConfig, info, env, loaded, cameras, seeds: list[int], stride: int, say,
                     bar) -> tuple[list, list | None]:
    """Every held-out seed with the policy in `env` (closed at the end); returns the results and
    the first episode's frames (when a video is asked for)."""
    from egoman_robot.export.generate import kitchen_target

    policy, preprocessor, postprocessor = loaded
    results, frames = [], ([] if config.video else None)
    try:
        for index, seed in enumerate(seeds):
            target = kitchen_target(info.settings.task, index)
            r = run_policy_episode(env, policy, preprocessor, postprocessor, cameras, seed, stride, target,
                                   config.max_steps, frames if index == 0 else None)
            results.append(r)
            say(f"policy   seed {seed}: task {'success' if r['success'] else 'failure'} (progress {r['progress']}, "
                f"peak contact {r['peak_contact_force_n']} N, {r['sim_s']} s simulated, {r['wall_s']} s)")
            if bar is not None:
                bar.update(1)
    finally:
        env.close()
    return results, frames


def _baseline_episodes(info, seeds: list[int], say, bar) -> list[dict]:
    """The plan-following baseline (the export's own pipeline) on the same seeds."""
    from egoman_robot.export.generate import close_worker_cache, kitchen_target

    baseline = []
    try:
        for index, seed in enumerate(seeds):
            b = run_baseline_episode(info.settings, seed, index, kitchen_target(info.settings.task, index))
            baseline.append(b)
            say(f"baseline seed {seed}: task {'success' if b['success'] else 'failure: ' + b['reason']} "
                f"(progress {b['progress']}, peak contact {b['peak_contact_force_n']} N)")
            if bar is not None:
                bar.update(1)
    finally:
        close_worker_cache()
    return baseline


def _max_episode_s(config: EvalConfig, info) -> float:
    return config.max_episode_s or max(8.0, 1.5 * info.longest_episode_s)


def _judge(rows: list[dict], max_contact_n: float | None) -> None:
    """Success by the task rule, and under the contact-force limit when one is set."""
    for r in rows:
        r["task_success"] = r["success"]
        if max_contact_n is not None:
            r["success"] = bool(r["task_success"] and r["peak_contact_force_n"] <= max_contact_n)


def _mean_peak(rows: list[dict]) -> float | None:
    return round(float(np.mean([r["peak_contact_force_n"] for r in rows])), 1) if rows else None


def _max_peak(rows: list[dict]) -> float | None:
    return round(float(np.max([r["peak_contact_force_n"] for r in rows])), 1) if rows else None


def _result(config: EvalConfig, info, policy, summary: dict, dataset, cameras, seeds, stride, results, baseline,
            video) -> dict:
    n = len(seeds)
    ran = config.baseline
    return {
        "policy": str(Path(config.policy).resolve()), "policy_type": policy.config.type, "dataset": str(dataset),
        "task": info.settings.task, "cameras": list(cameras), "seeds": seeds, "fps": info.fps, "stride": stride,
        "max_episode_s": _max_episode_s(config, info), "max_steps": config.max_steps,
        "max_contact_n": config.max_contact_n, "inference": dict(config.inference), "force_guard": config.force_guard,
        "policy_successes": sum(r["success"] for r in results), "episodes": n,
        "policy_success_rate": sum(r["success"] for r in results) / n if n else 0.0,
        "baseline_successes": sum(b["success"] for b in baseline) if ran else None,
        "baseline_success_rate": (sum(b["success"] for b in baseline) / n if n else 0.0) if ran else None,
        "policy_task_successes": sum(r["task_success"] for r in results),
        "baseline_task_successes": sum(b["task_success"] for b in baseline) if ran else None,
        "policy_mean_peak_contact_n": _mean_peak(results), "baseline_mean_peak_contact_n": _mean_peak(baseline),
        "policy_max_peak_contact_n": _max_peak(results), "baseline_max_peak_contact_n": _max_peak(baseline),
        "baseline": "export pipeline (generate_episode) with the dataset's settings" if ran else None,
        "training": {k: summary.get(k) for k in ("episodes", "frames", "steps", "wall_s", "s_per_step", "final_loss")},
        "policy_episodes": results, "baseline_episodes": baseline, "video": video,
    }


def evaluate(config: EvalConfig, log=print) -> dict:
    """The policy on held-out seeds, and the plan-following baseline on the same seeds; writes
    the result JSON (default POLICY/eval.json) and returns it."""
    from egoman_robot.compose.recording import stride_for

    torch.set_num_threads(config.threads)
    policy, preprocessor, postprocessor, summary = load_policy(config.policy, config.inference)
    dataset = config.dataset or summary.get("dataset")
    if not dataset:
        raise EgomanError(f"{config.policy} has no {SUMMARY}: pass --dataset")
    info = dataset_info(dataset)
    cameras = policy_cameras(policy)
    seeds = list(config.seeds) if config.seeds is not None else held_out_seeds(info, config.episodes, config.first_seed)
    used = sorted(set(seeds) & set(info.attempt_seeds))
    if used:
        log(f"warning: seeds {used} were attempted by the dataset's export (not held out)")
    reads = policy.config.env_state_feature
    if reads is not None and (info.environment_state_names is None or reads.shape[0] != len(info.environment_state_names)):
        raise EgomanError(f"{config.policy} reads {reads.shape[0]} object-state values; dataset {dataset} names "
                          f"{len(info.environment_state_names or ())}")
    max_episode_s = _max_episode_s(config, info)
    env = make_env(info, (), max_episode_s, config.force_guard)
    stride = stride_for(info.fps, env.unwrapped.task.control_dt)
    seen = f"cameras {', '.join(cameras)}" if cameras else "state + object state"
    log(f"evaluating {config.policy} ({policy.config.type}, {seen}) on {info.settings.task}, "
        f"seeds {seeds[0]}..{seeds[-1]}, queried at {info.fps} Hz (every {stride} control steps), "
        f"at most {max_episode_s:.1f} s per episode")
    bar = _progress_bar(config, len(seeds) * (2 if config.baseline else 1))
    say = bar.write if bar is not None else log
    results, frames = _policy_episodes(config, info, env, (policy, preprocessor, postprocessor), cameras, seeds,
                                       stride, say, bar)
    baseline = _baseline_episodes(info, seeds, say, bar) if config.baseline else []
    if bar is not None:
        bar.close()
    video = None
    if config.video and frames:
        from egoman_robot.viz.video import write_video

        video = str(write_video(config.video, np.stack(frames), fps=info.fps))
    _judge(results + baseline, config.max_contact_n)
    result = _result(config, info, policy, summary, dataset, cameras, seeds, stride, results, baseline, video)
    out = Path(config.out) if config.out else Path(config.policy) / RESULT
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    result["eval_json"] = str(out)
    return result


def table(result: dict) -> str:
    t = result["training"]
    n = result["episodes"]
    limit = result.get("max_contact_n")
    rule = f" (peak contact <= {limit:g} N)" if limit is not None else ""
    ran = result["baseline_successes"] is not None
    rows = [("task", result["task"]),
            ("held-out seeds", f"{result['seeds'][0]}..{result['seeds'][-1]} ({n})" if n else "-"),
            (f"policy ({result['policy_type']}) success by the task rule", f"{result['policy_task_successes']}/{n}"),
            (f"policy ({result['policy_type']}) success{rule}", f"{result['policy_successes']}/{n}"),
            ("baseline (plan following) success by the task rule",
             f"{result['baseline_task_successes']}/{n}" if ran else "not run"),
            (f"baseline (plan following) success{rule}", f"{result['baseline_successes']}/{n}" if ran else "not run"),
            ("peak contact policy: mean / max",
             f"{result['policy_mean_peak_contact_n']} / {result['policy_max_peak_contact_n']} N"),
            ("peak contact baseline: mean / max",
             f"{result['baseline_mean_peak_contact_n']} / {result['baseline_max_peak_contact_n']} N" if ran else "-"),
            ("training episodes / frames", f"{t.get('episodes')} / {t.get('frames')}"),
            ("training steps", str(t.get("steps"))),
            ("training time", f"{t['wall_s']:.0f} s ({t['s_per_step']:.3f} s/step)" if t.get("wall_s") is not None else "-"),
            ("final training loss", f"{t['final_loss']:.4f}" if t.get("final_loss") is not None else "-")]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True, help="the folder train_policy.py wrote")
    parser.add_argument("--dataset", default=None, help="default: the one the policy was trained on")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--seeds", default=None, help="comma-separated seeds (instead of --episodes/--first-seed)")
    parser.add_argument("--max-episode-s", type=float, default=None)
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--max-contact-n", default=limit_text(EvalConfig.max_contact_n),
                        help="count an episode whose peak robot contact force exceeds this (N) as a failure, as the "
                             "export does (a flailing arm can slam a laptop shut: the task's rule alone passes it); "
                             "'off': the task rule alone (default %(default)s)")
    parser.add_argument("--video", default=None, help="write the first policy episode to this mp4")
    parser.add_argument("--inference", action="append", default=[], metavar="FIELD=JSON",
                        help="act with other inference settings of the same weights, e.g. --inference n_action_steps=1 "
                             "--inference temporal_ensemble_coeff=0.01 (ACT); "
                             + "; ".join(f"{k}: {', '.join(sorted(v))}" for k, v in INFERENCE_FIELDS.items()))
    parser.add_argument("--force-guard", action="store_true",
                        help="run the policy under the force guard of the export's compliant rollouts (a joint target "
                             "that pushes harder than the guard's limit is taken back)")
    parser.add_argument("--out", default=None, help="eval.json path (default POLICY/eval.json)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    config = EvalConfig(policy=args.policy, dataset=args.dataset, episodes=args.episodes, first_seed=args.first_seed,
                        seeds=tuple(int(s) for s in args.seeds.split(",")) if args.seeds else None,
                        max_episode_s=args.max_episode_s, baseline=not args.no_baseline,
                        max_contact_n=contact_limit(args.max_contact_n), video=args.video,
                        inference=parse_fields(args.inference, "--inference"), force_guard=args.force_guard,
                        out=args.out, threads=args.threads,
                        progress=not args.no_progress)
    # before the episodes: an output that cannot be written is refused now, not after the work
    outputs = {"--out": (Path(config.out) if config.out else Path(config.policy) / RESULT, "file")}
    if config.video:
        outputs["--video"] = (Path(config.video), "file")
    check_paths(outputs)
    result = evaluate(config)
    print(table(result))
    print(f"wrote {result['eval_json']}" + (f" and {result['video']}" if result["video"] else ""))


if __name__ == "__main__":
    sys.exit(run_script(main))
