"""Augmentation over a few source demonstrations: does adding episodes exported from predictions
on new scenes lift a policy trained on a handful of demonstrations?

    python sim_eval/augmentation.py [--tasks open-drawer,...] [--sources 10] [--added 200] [--steps 3000]
        [--epochs E] [--policy act|diffusion] [--set FIELD=JSON ...] [--inference FIELD=JSON ...]
        [--eval-seed S] [--device cpu|cuda] [--loader-workers N] [--out out/augmentation] [--scaling out/data_scaling]

Per task: SOURCES scripted human demonstrations (the stand-in for the few a lab collects; scenes
from SOURCE_SEED on, which no export, training or evaluation uses) as their own export; the
predicted-snap export of data_scaling.py (scenes from its EXPORT_SEED on; grown here to ADDED
episodes, shared with the data-scaling runs); `egoman-robot merge` of the two (the demonstrations
first). Two low-dimensional policies, the same configuration and steps: one on the demonstrations
only, one on the merge's first SOURCES + ADDED episodes. Both, and the plan-following baseline,
on data_scaling.py's held-out evaluation seeds. The policy options are data_scaling.py's (RUN names
the policy, its --set fields and --epochs; --inference and --eval-seed make an evaluation VARIANT
of the same policies). Every stage is written as it ends and skipped on a rerun (resume):
OUT/TASK/{source, merged, RUN/{source,augmented}/{policy,eval[VARIANT].json}, results[VARIANT].json},
then OUT/RUN/results[VARIANT].json and OUT/RUN/augmentation[VARIANT].png (success per task, both
policies and the baseline). Runs on disjoint --tasks may share OUT (one per core).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import textwrap
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `policies` and `sim_eval` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from egoman_robot.atomic_write import atomic_path
from egoman_robot.cli.args import Ranged
from egoman_robot.output_paths import check_paths
from sim_eval.data_scaling import (
    TASKS,
    _say,
    add_policy_options,
    baseline_stage,
    export_stage,
    policy_run,
    task_list,
    train_and_evaluate,
)

SOURCE_SEED = 20000
SOURCES = 10
ADDED = 200


def merged_stage(task: str, folder: Path, source: Path, predicted: Path, sources: int, added: int) -> Path:
    """FOLDER/merged: the demonstrations then the predicted episodes (remade when a part grew)."""
    from egoman_robot.export.journal import read_journal
    from egoman_robot.export.merge import merge_exports

    out = folder / "merged"
    if out.exists():
        counts = [p["episodes"] for p in read_journal(out)["parts"]]
        if counts[0] >= sources and counts[1] >= added:
            return out
        shutil.rmtree(out)
    report = merge_exports([source, predicted], out)
    for line in report.lines():
        _say(f"{task}: {line.strip()}")
    return out


def plot(results: dict, path: Path) -> None:
    import numpy as np
    from matplotlib.figure import Figure

    tasks = list(results["tasks"])
    fig = Figure(figsize=(1.6 * len(tasks) + 2, 3.4))
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(tasks))
    for i, (key, label) in enumerate((("source", f"{results['sources']} demonstrations"),
                                      ("augmented", f"+ {results['added']} predicted"), ("baseline", "plan following"))):
        values = [results["tasks"][t][key]["successes"] / max(results["tasks"][t][key]["episodes"], 1) for t in tasks]
        ax.bar(x + (i - 1) * 0.27, values, 0.27, label=label)
    ax.set_xticks(x, tasks, fontsize=8)
    ax.set_ylim(0, 1.25)  # room above the bars for the legend
    ax.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_ylabel("force-limited success, held-out seeds")
    ax.legend(fontsize=7, ncol=3, loc="upper center")
    steps = f"{results['steps']} steps" + (f" or {results['epochs']:g} epochs" if results.get("epochs") else "")
    seeds = results["eval_seeds"]
    shown = "".join(f", {k}={v}" for k, v in {**results.get("policy_overrides", {}), **results.get("inference", {})}.items())
    title = f"low-dimensional {results['policy']} policies, {steps}, seeds {seeds[0]}-{seeds[-1]}{shown}"
    ax.set_title(textwrap.fill(title, 12 * len(tasks) + 36), fontsize=8)  # wrapped to the figure's width
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", type=task_list, default=list(TASKS))
    p.add_argument("--sources", type=Ranged(int, 1, 10**5), default=SOURCES)
    p.add_argument("--added", type=Ranged(int, 1, 10**5), default=ADDED)
    add_policy_options(p, "act", images=False)
    p.add_argument("--out", type=Path, default=Path("out/augmentation"))
    p.add_argument("--scaling", type=Path, default=Path("out/data_scaling"), help="data_scaling.py's --out")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    check_paths({"--out": (args.out, "folder"), "--scaling": (args.scaling, "folder")})
    run = policy_run(args)
    start = time.perf_counter()
    for task in args.tasks:
        folder = args.out / task
        folder.mkdir(parents=True, exist_ok=True)
        source = export_stage(task, folder, args.sources, "scripted", "snap", first_seed=SOURCE_SEED, name="source")
        scaling = args.scaling / "predicted-snap" / task
        predicted = export_stage(task, scaling, args.added, "model", "snap")
        merged = merged_stage(task, folder, source, predicted, args.sources, args.added)
        row = {"baseline": baseline_stage(task, scaling, predicted, run.seeds, run.max_contact_n,
                                          f"baseline{run.seed_tag}.json")}
        row["source"] = train_and_evaluate(run, task, folder, source, args.sources, "source")
        row["augmented"] = train_and_evaluate(run, task, folder, merged, args.sources + args.added, "augmented")
        _say(f"{task}: {args.sources} demonstrations {row['source']['successes']}/{row['source']['episodes']}, "
             f"+ {args.added} predicted {row['augmented']['successes']}/{row['augmented']['episodes']} (force-limited); "
             f"baseline {row['baseline']['successes']}; {time.perf_counter() - start:.0f} s")
        name = f"results{run.variant}.json"
        with atomic_path(folder / run.name / name) as tmp:
            tmp.write_text(json.dumps(row, indent=1))
        rows = {t: json.loads((args.out / t / run.name / name).read_text())
                for t in TASKS if (args.out / t / run.name / name).exists()}
        results = {"policy": run.policy, "policy_overrides": run.overrides, "steps": run.steps, "epochs": run.epochs,
                   "inference": run.inference, "sources": args.sources, "added": args.added,
                   "source_first_seed": SOURCE_SEED, "eval_seeds": run.seeds, "max_contact_n": run.max_contact_n,
                   "tasks": rows}
        (args.out / run.name).mkdir(parents=True, exist_ok=True)
        with atomic_path(args.out / run.name / name) as tmp:
            tmp.write_text(json.dumps(results, indent=1))
        with atomic_path(args.out / run.name / f"augmentation{run.variant}.png") as tmp:
            plot(results, tmp)
    print(f"wrote {args.out / run.name}/results{run.variant}.json and augmentation{run.variant}.png; "
          f"{time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    from policies.common import run_script

    sys.exit(run_script(main))
