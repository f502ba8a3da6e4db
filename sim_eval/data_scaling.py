"""Data scaling: does more exported data make low-dimensional policies better, and where does it
saturate? Per task: one camera-less export of successful episodes, policies trained on its first
N episodes (nested subsets), each evaluated on held-out seeds next to the plan-following baseline.

    python sim_eval/data_scaling.py [--tasks open-drawer,...] [--sizes 10,30,100,300] [--steps 3000]
        [--epochs E] [--policy diffusion|act] [--set FIELD=JSON ...] [--inference FIELD=JSON ...]
        [--source model|scripted] [--mode snap|anchored|rigid] [--target-noise RAD]
        [--cameras front,wrist [--image-size 96] [--image-augment none|affine|lerobot]] [--device cpu|cuda]
        [--loader-workers W] [--export-only]
        [--out out/data_scaling]

Stages, each written as it finishes and skipped on a rerun (resume), for each N (smallest first)
and each task: OUT/TAG/TASK/data (the export, grown to N episodes; itself resumable),
OUT/TAG/TASK/baseline.json (the export's pipeline on the evaluation seeds), and
OUT/TAG/TASK/RUN/nN/{policy, eval.json}. TAG names the data source (`predicted-snap` by default),
RUN the policy configuration (`diffusion`, `act`, `diffusion-prediction_type=sample`, ...; a
vision run's image augmentation ends it: `act-augment=affine`): runs of several configurations
share the exports. After each stage: OUT/TAG/TASK/RUN/results.json,
and from all tasks' OUT/TAG/RUN/results.json (per task and N: success by the task rule and under
the contact force limit, mean and maximum peak force, the baseline's) and OUT/TAG/RUN/data_scaling.png.
Runs on disjoint --tasks may share OUT (one per core).

Seeds: the export's scenes start at EXPORT_SEED (no predictor training, tuning or evaluation used
them); the evaluation's are EVAL_SEED.. (held out from the export and from everything else).
Policies: lerobot's diffusion policy on observation.state + observation.environment_state
(policies/train_policy.py's low-dimensional configuration), or with --cameras on the state and
those cameras' images (its vision configuration; the export's TAG names the cameras and their
size), one core (or --device cuda: training on a GPU, the evaluation on the CPU), the same
--steps for every N;
with --epochs E, at least E passes over the N episodes' frames (steps = max(--steps, E·frames/batch)),
in the run `RUN-epochs=E`, which takes over a size's policy from RUN where its steps come out equal.
--inference evaluates the same policies with other inference settings (evaluate_policy.py's, e.g.
ACT's temporal ensembling), --eval-seed on other seeds (a confirmation on scenes no run has
seen): nN/eval-VARIANT.json, baseline-seedsS.json, RUN/results-VARIANT.json and its plot.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if __package__ in (None, ""):  # run as a script: make `policies` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from egoman_robot.atomic_write import atomic_path
from egoman_robot.cli.args import SEED, TARGET_NOISE_RAD, Ranged
from egoman_robot.errors import EgomanError
from egoman_robot.export.settings import DEFAULT_MAX_CONTACT_N, ExportSettings
from egoman_robot.output_paths import check_paths

if TYPE_CHECKING:
    from policies.image_augment import ImageAugment
    from policies.train_policy import Device

TASKS = ("open-drawer", "open-cabinet", "pick-bottle", "close-laptop", "open-fridge")
SIZES = (10, 30, 100, 300)
EXPORT_SEED = 10000
EVAL_SEED = 5000
EVAL_EPISODES = 20
IMAGE_SIZE = 96  # (pixels, square) of the cameras of an export with cameras (the vision policies')


def _say(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", flush=True)


def data_tag(source: str, mode: str, target_noise_rad: float = 0.0, cameras: tuple[str, ...] = (),
             image_size: int = IMAGE_SIZE) -> str:
    """The export's folder name: `predicted-snap`, `scripted-snap-noise0.02`, `predicted-snap-front+wrist96`."""
    noise = f"-noise{target_noise_rad:g}" if target_noise_rad else ""
    images = f"-{'+'.join(cameras)}{image_size}" if cameras else ""
    return f"{'predicted' if source == 'model' else 'scripted'}-{mode}{noise}{images}"


def export_stage(task: str, folder: Path, episodes: int, source: str, mode: str, first_seed: int = EXPORT_SEED,
                 name: str = "data", target_noise_rad: float = 0.0, cameras: tuple[str, ...] = (),
                 image_size: int = IMAGE_SIZE) -> Path:
    """FOLDER/NAME grown to `episodes` successful episodes (resumed if it exists): camera-less, or
    the images of `cameras` at image_size x image_size."""
    from egoman_robot.export.journal import read_journal
    from egoman_robot.export.runner import export
    from egoman_robot.export.settings import RunConfig

    data = folder / name
    settings = ExportSettings(task=task, first_seed=first_seed, source=source, mode=mode, cameras=tuple(cameras),
                              image_size=(image_size, image_size), target_noise_rad=target_noise_rad)
    if data.exists():  # grown with the settings it began with (defaults change between versions)
        journal = read_journal(data)
        begun = ExportSettings.from_json(journal["settings"])
        asked = (task, first_seed, source, mode, target_noise_rad, tuple(cameras))
        if ((begun.task, begun.first_seed, begun.source, begun.mode, begun.target_noise_rad, tuple(begun.cameras))
                != asked or (cameras and tuple(begun.image_size) != (image_size, image_size))):
            raise SystemExit(f"{data} was exported with other settings: {begun}")
        settings = begun
        held = sum(bool(a["success"]) for a in journal["attempts"])
        if held >= episodes:  # nothing to export: not even opened (an earlier version's layout stays usable)
            _say(f"{task}: export holds {held} episodes")
            return data
    report = export(settings, RunConfig(episodes=episodes, workers=0, max_attempts=4 * episodes + 20), data,
                    resume=data.exists(), progress=True, log=_say)
    _say(f"{task}: export holds {report.episodes} episodes ({report.attempts} attempts this run)")
    return data


def baseline_stage(task: str, folder: Path, data: Path, seeds: list[int], limit: float,
                   name: str = "baseline.json") -> dict:
    """The plan-following baseline on the evaluation seeds (the export's own pipeline)."""
    from policies.common import dataset_info
    from policies.evaluate_policy import run_baseline_episode

    path = folder / name
    rows = json.loads(path.read_text())["episodes"] if path.exists() else []
    info = dataset_info(data)
    for index, seed in enumerate(seeds[len(rows):], start=len(rows)):
        rows.append(run_baseline_episode(info.settings, seed, index, None))
        _say(f"{task}: baseline seed {seed}: {'success' if rows[-1]['success'] else 'failure'}, "
             f"peak {rows[-1]['peak_contact_force_n']} N")
        path.write_text(json.dumps({"seeds": seeds, "episodes": rows}, indent=1))
    return _score(rows, limit)


def _score(rows: list[dict], limit: float) -> dict:
    forces = [r["peak_contact_force_n"] for r in rows]
    return {"episodes": len(rows), "task_successes": sum(bool(r["success"]) for r in rows),
            "successes": sum(bool(r["success"]) and r["peak_contact_force_n"] <= limit for r in rows),
            "mean_peak_n": round(float(np.mean(forces)), 1) if forces else None,
            "max_peak_n": round(float(np.max(forces)), 1) if forces else None}


def training_steps(data: Path, n: int, steps: int, epochs: float | None, batch: int) -> int:
    """`steps`, or more where `epochs` passes over the first n episodes' frames take more."""
    from egoman_robot.export.journal import read_journal

    if epochs is None:
        return steps
    frames = sum([a["frames"] for a in read_journal(data)["attempts"] if a["success"]][:n])
    return max(steps, math.ceil(epochs * frames / batch))


def adopt(run: Path, base: Path, steps: int, seeds: list[int], limit: float) -> bool:
    """Link RUN/nN to the base run's policy where it trained the same steps (and copy its evaluation
    where that used the same seeds and force limit)."""
    summary = base / "policy" / "train_summary.json"
    if run.exists() or not summary.exists() or json.loads(summary.read_text())["steps"] != steps:
        return False
    run.mkdir(parents=True)
    (run / "policy").symlink_to(Path("..") / ".." / base.parent.name / base.name / "policy")
    if (base / "eval.json").exists():
        result = json.loads((base / "eval.json").read_text())
        if result["seeds"] == seeds and result["max_contact_n"] == limit:
            (run / "eval.json").write_text(json.dumps(result, indent=1))
    return True


def check_saved_policy(policy: Path, run: PolicyRun, data: Path) -> None:
    """Refuse to reuse a policy saved by an earlier version as another type or backbone norm than
    the run's configuration now trains (a vision ACT was lerobot's own before egoman_act)."""
    from egoman_robot.lerobot_policies import EgomanACTConfig
    from policies.common import dataset_info
    from policies.train_policy import policy_config

    settings = dataset_info(data).settings
    want = policy_config(run.policy, tuple(settings.image_size) if settings.cameras else None, dict(run.overrides))
    saved = json.loads((policy / "config.json").read_text())
    norm = want.backbone_norm if isinstance(want, EgomanACTConfig) else None
    if saved.get("type") != want.type or saved.get("backbone_norm") != norm:
        raise EgomanError(f"{policy}: a {saved.get('type')!r} policy (backbone norm {saved.get('backbone_norm')}) from "
                          f"an earlier version, where this run now trains {want.type!r} (backbone norm {norm}): "
                          f"move it away to train it again")


def policy_stage(run: PolicyRun, task: str, folder: Path, data: Path, n: int, steps: int, name: str | None = None) -> dict:
    """FOLDER/NAME (nN by default; FOLDER is OUT/TAG/TASK/RUN): the run's policy trained on the first
    n episodes of DATA for `steps` (unless it is there), evaluated on the run's seeds and inference
    settings (unless that evaluation is there); its score."""
    from policies.evaluate_policy import EvalConfig, evaluate
    from policies.train_policy import TrainConfig, train

    folder = folder / (name or f"n{n}")
    policy = folder / "policy"
    if (policy / "train_summary.json").exists():
        check_saved_policy(policy, run, data)
    else:
        start = time.perf_counter()
        train(TrainConfig(dataset=str(data), out=str(policy), policy=run.policy, cameras=None, episodes=n, steps=steps,
                          log_every=500, progress=False, overrides=dict(run.overrides), device=run.device,
                          num_workers=run.loader_workers, image_augment=run.image_augment),
              log=lambda m: _say(f"{task} N={n}: {m}"))
        _say(f"{task} N={n}: trained in {time.perf_counter() - start:.0f} s")
    result_path = folder / f"eval{run.variant}.json"
    if not result_path.exists():
        evaluate(EvalConfig(policy=str(policy), seeds=tuple(run.seeds), baseline=False, max_contact_n=run.max_contact_n,
                            inference=dict(run.inference), out=str(result_path), progress=False),
                 log=lambda m: _say(f"{task} N={n}: {m}"))
    result = json.loads(result_path.read_text())
    training = json.loads((policy / "train_summary.json").read_text())
    return {**_score([{**r, "success": r["task_success"]} for r in result["policy_episodes"]], run.max_contact_n),
            "train_s": training["wall_s"], "steps": training["steps"], "frames": training["frames"]}


def plot(results: dict, path: Path, title: str) -> None:
    from matplotlib.figure import Figure

    tasks = list(results["tasks"])
    fig = Figure(figsize=(3.2 * len(tasks), 3.2))
    for i, task in enumerate(tasks):
        ax = fig.add_subplot(1, len(tasks), i + 1)
        row = results["tasks"][task]
        sizes = sorted(int(n) for n in row["policies"])
        for key, style, label in (("successes", "-o", "force-limited"), ("task_successes", "--o", "task rule")):
            ax.plot(sizes, [row["policies"][str(n)][key] / row["policies"][str(n)]["episodes"] for n in sizes], style,
                    label=f"policy, {label}", color="#1f77b4", alpha=1.0 if key == "successes" else 0.5)
        if row.get("baseline"):
            b = row["baseline"]
            ax.axhline(b["successes"] / b["episodes"], color="#2ca02c", label="plan following (force-limited)")
        ax.set_xscale("log")
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.set_xticks([], minor=True)  # no log-scale minor labels (2x10^2) between the sizes
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("training episodes N")
        if i == 0:
            ax.set_ylabel("success on held-out seeds")
            ax.legend(fontsize=6, loc="lower right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _fields_tag(fields: dict) -> str:
    """`-k=v` per field, sorted: how run and evaluation names carry their settings."""
    return "".join(f"-{k}={v if isinstance(v, str) else json.dumps(v).replace(' ', '')}" for k, v in sorted(fields.items()))


@dataclass(frozen=True)
class PolicyRun:
    """What the policy options name: the run's folder name, its base run's (a run with epochs takes
    over the base run's policies where the steps come out equal), the evaluation variant's file tag
    (inference settings, then other seeds) and the evaluation seeds."""

    policy: str
    steps: int
    epochs: float | None
    overrides: dict
    inference: dict
    seeds: list[int]
    max_contact_n: float
    images: bool = False  # a vision policy: its batch, not the low-dimensional one, sizes --epochs
    device: Device = "cpu"  # where it trains (not part of its name: the same policy, trained faster)
    loader_workers: int = 0  # DataLoader processes decoding the training videos
    image_augment: ImageAugment = "none"  # transforms of a vision policy's training frames

    @property
    def base_name(self) -> str:
        augment = "" if self.image_augment == "none" else f"-augment={self.image_augment}"
        return self.policy + _fields_tag(self.overrides) + augment

    @property
    def name(self) -> str:
        return self.base_name if self.epochs is None else f"{self.base_name}-epochs={self.epochs:g}"

    @property
    def seed_tag(self) -> str:  # files beside the default seeds'
        return "" if self.seeds[0] == EVAL_SEED else f"-seeds{self.seeds[0]}"

    @property
    def variant(self) -> str:
        return _fields_tag(self.inference) + self.seed_tag

    def steps_for(self, data: Path, n: int) -> int:
        from policies.train_policy import IMAGE_BATCH, LOW_DIM_BATCH

        return training_steps(data, n, self.steps, self.epochs, IMAGE_BATCH if self.images else LOW_DIM_BATCH)


def train_and_evaluate(run: PolicyRun, task: str, folder: Path, data: Path, n: int, name: str | None = None) -> dict:
    """FOLDER/RUN/NAME (nN by default): the policy trained on the first n episodes of DATA (or taken
    over from the base run's), evaluated on the run's seeds and inference settings; its score."""
    name = name or f"n{n}"
    steps = run.steps_for(data, n)
    if run.name != run.base_name and adopt(folder / run.name / name, folder / run.base_name / name, steps, run.seeds,
                                           run.max_contact_n):
        _say(f"{task} N={n}: {steps} steps, as {run.base_name} trained it: its policy taken over")
    return policy_stage(run, task, folder / run.name, data, n, steps, name)


def size_list(text: str) -> list[int]:
    """--sizes: comma-separated episode counts, each at least 1."""
    try:
        sizes = [int(n) for n in text.split(",") if n]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 1 or max(sizes) > 10**6:
        raise argparse.ArgumentTypeError(f"must be episode counts from 1 to 1000000, e.g. 10,30,100, not {text!r}")
    return sizes


def camera_list(text: str) -> tuple[str, ...]:
    """--cameras: comma-separated camera names of the tasks (ego, front, wrist), or none."""
    from egoman_robot.cli.args import camera_list as parse
    from egoman_robot.sim.interface import CAMERAS

    refusal = argparse.ArgumentTypeError(f"must be some of {', '.join(CAMERAS)} (comma-separated) or none, not {text!r}")
    try:
        cameras = parse(text)
    except EgomanError:  # names nothing
        raise refusal from None
    if any(c not in CAMERAS for c in cameras) or len(set(cameras)) != len(cameras):
        raise refusal
    return cameras


def task_list(text: str) -> list[str]:
    """--tasks: comma-separated task names, each a known task, at least one."""
    from egoman_robot.sim.task_names import TASK_NAMES

    tasks = [t for t in text.split(",") if t]
    unknown = [t for t in tasks if t not in TASK_NAMES]
    if unknown or not tasks:
        raise argparse.ArgumentTypeError(f"must name known tasks ({', '.join(TASK_NAMES)}), not {text!r}")
    return tasks


def add_policy_options(p: argparse.ArgumentParser, policy: str, images: bool = True) -> None:
    """The options of a policy run (PolicyRun), shared by the experiments that train and evaluate;
    `images`: the experiment may train vision policies (it takes --image-augment)."""
    p.add_argument("--steps", type=Ranged(int, 1, 10**7), default=3000,
                   help="training steps for every N (default %(default)s)")
    p.add_argument("--epochs", type=Ranged(float, 0, 10**4, above=True), default=None,
                   help="train at least this many passes over the N episodes' frames (more steps than --steps)")
    p.add_argument("--policy", default=policy, choices=("diffusion", "act"))
    p.add_argument("--set", action="append", default=[], metavar="FIELD=JSON",
                   help="a policy config field over train_policy.py's low-dimensional one, e.g. prediction_type=\"sample\"")
    p.add_argument("--inference", action="append", default=[], metavar="FIELD=JSON",
                   help="evaluate with these inference settings, e.g. n_action_steps=1 (evaluate_policy.py's)")
    p.add_argument("--eval-episodes", type=Ranged(int, 1, 10**4), default=EVAL_EPISODES)
    p.add_argument("--eval-seed", type=SEED, default=EVAL_SEED,
                   help="first evaluation seed (default %(default)s); others confirm on scenes no run has seen")
    p.add_argument("--max-contact-n", type=Ranged(float, 0, 10**5), default=DEFAULT_MAX_CONTACT_N)
    from policies.image_augment import IMAGE_AUGMENTS
    from policies.train_policy import DEVICES, TrainConfig

    p.add_argument("--device", default=TrainConfig.device, choices=DEVICES,
                   help="train on the CPU or a CUDA GPU (default %(default)s; evaluation runs on the CPU)")
    p.add_argument("--loader-workers", type=Ranged(int, 0, 64), default=TrainConfig.num_workers,
                   help="DataLoader processes decoding a vision policy's training videos (default %(default)s)")
    if images:
        p.add_argument("--image-augment", default=TrainConfig.image_augment, choices=IMAGE_AUGMENTS,
                       help="transforms of a vision policy's training frames (train_policy.py's; default %(default)s)")
    else:
        p.set_defaults(image_augment=TrainConfig.image_augment)


def policy_run(args: argparse.Namespace, images: bool = False, trains: bool = True) -> PolicyRun:
    """The run the options name, its settings checked before any stage: --set a valid
    configuration of the policy (with images: its vision one), --inference its inference fields,
    and where it trains, --device one this machine has."""
    from policies.common import parse_fields
    from policies.evaluate_policy import check_inference
    from policies.train_policy import check_device, check_overrides

    run = PolicyRun(args.policy, args.steps, args.epochs, parse_fields(args.set, "--set"),
                    parse_fields(args.inference, "--inference"),
                    list(range(args.eval_seed, args.eval_seed + args.eval_episodes)), args.max_contact_n, images,
                    args.device, args.loader_workers, args.image_augment)
    if run.image_augment != "none" and not images:
        raise EgomanError(f"--image-augment {run.image_augment}: these policies see no images")
    try:
        check_inference(run.policy, run.inference)
    except EgomanError as exc:
        raise EgomanError(f"--inference {exc}") from None
    check_overrides(run.policy, run.overrides, (IMAGE_SIZE, IMAGE_SIZE) if images else None, "--set")
    if trains:  # the training device must be on this machine
        try:
            check_device(run.device)
        except EgomanError as exc:
            raise EgomanError(f"--device: {exc}") from None
    return run


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", type=task_list, default=list(TASKS))
    p.add_argument("--sizes", type=size_list, default=list(SIZES))
    add_policy_options(p, "diffusion")
    p.add_argument("--source", default="model", choices=("model", "scripted"))
    p.add_argument("--mode", default="snap", choices=("snap", "anchored", "rigid"))
    p.add_argument("--target-noise", type=TARGET_NOISE_RAD, default=0.0, metavar="RAD",
                   help="the export's offsets on the executed joint targets (export --target-noise; default none)")
    p.add_argument("--cameras", type=camera_list, default=(), metavar="CAMERA,...",
                   help="export these cameras too and train vision policies on them and the state (default none: "
                        "low-dimensional policies on the state and the object state)")
    p.add_argument("--image-size", type=Ranged(int, 16, 512), default=IMAGE_SIZE,
                   help="the cameras' square image size in pixels (default %(default)s)")
    p.add_argument("--export-only", action="store_true",
                   help="make (or grow) the exports and stop: e.g. here, before training on a GPU machine")
    p.add_argument("--out", type=Path, default=Path("out/data_scaling"))
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    tasks, sizes = args.tasks, sorted(args.sizes)
    check_paths({"--out": (args.out, "folder")})
    run = policy_run(args, images=bool(args.cameras), trains=not args.export_only)
    tag = data_tag(args.source, args.mode, args.target_noise, args.cameras, args.image_size)
    root = args.out / tag
    seeds, variant = run.seeds, run.variant
    start = time.perf_counter()
    setup = {"source": args.source, "mode": args.mode, "sizes": sizes, "steps": run.steps, "epochs": run.epochs,
             "eval_seeds": seeds, "policy": run.policy, "policy_overrides": run.overrides, "inference": run.inference,
             "export_first_seed": EXPORT_SEED, "max_contact_n": run.max_contact_n, "target_noise_rad": args.target_noise,
             "cameras": list(args.cameras), "image_size": args.image_size if args.cameras else None}
    # Sizes outermost: every task's curve grows together (the export of the next size resumes the last).
    for n in sizes:
        for task in tasks:
            folder = root / task
            folder.mkdir(parents=True, exist_ok=True)
            data = export_stage(task, folder, n, args.source, args.mode, target_noise_rad=args.target_noise,
                                cameras=args.cameras, image_size=args.image_size)
            if args.export_only:
                continue
            (folder / run.name).mkdir(exist_ok=True)
            row_path = folder / run.name / f"results{variant}.json"  # one per task: runs on other tasks may share ROOT
            row = json.loads(row_path.read_text()) if row_path.exists() else {"policies": {}}
            row["baseline"] = baseline_stage(task, folder, data, seeds, run.max_contact_n, f"baseline{run.seed_tag}.json")
            row["policies"][str(n)] = r = train_and_evaluate(run, task, folder, data, n)
            _say(f"{task} N={n}: policy {r['successes']}/{r['episodes']} force-limited ({r['task_successes']} by the "
                 f"task rule), peak mean {r['mean_peak_n']} / max {r['max_peak_n']} N; baseline "
                 f"{row['baseline']['successes']}/{row['baseline']['episodes']}; {time.perf_counter() - start:.0f} s")
            with atomic_path(row_path) as tmp:
                tmp.write_text(json.dumps(row, indent=1))
            combine(root, run.name, setup, tag, variant)
    if args.export_only:
        print(f"exported {', '.join(tasks)} up to {sizes[-1]} episodes under {root}; {time.perf_counter() - start:.0f} s")
        return 0
    print(f"wrote {root / run.name / f'results{variant}.json'} and {root / run.name / f'data_scaling{variant}.png'}; "
          f"{time.perf_counter() - start:.0f} s")
    return 0


def combine(root: Path, run_name: str, setup: dict, tag: str, variant: str = "") -> dict:
    """ROOT/RUN/results[VARIANT].json and the plot from every task's results file of RUN (in TASKS order)."""
    name = f"results{variant}.json"
    rows = {task: json.loads((root / task / run_name / name).read_text())
            for task in TASKS if (root / task / run_name / name).exists()}
    results = {**setup, "tasks": rows}
    (root / run_name).mkdir(parents=True, exist_ok=True)
    with atomic_path(root / run_name / name) as tmp:
        tmp.write_text(json.dumps(results, indent=1))
    seeds = setup["eval_seeds"]
    with atomic_path(root / run_name / f"data_scaling{variant}.png") as tmp:
        steps = f"{setup['steps']} steps" + (f" or {setup['epochs']:g} epochs" if setup.get("epochs") else "")
        shown = ", ".join(f"{k}={v}" for k, v in setup.get("inference", {}).items())
        kind = "vision" if setup.get("cameras") else "low-dimensional"
        plot(results, tmp, f"{kind} {setup['policy']} policies on {tag} data, {steps}, "
                           f"seeds {seeds[0]}-{seeds[-1]}" + (f"; {shown}" if shown else ""))
    return results


if __name__ == "__main__":
    from policies.common import run_script

    sys.exit(run_script(main))
