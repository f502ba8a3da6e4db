"""Training data sources side by side at one N: data_scaling.py results (its results*.json), each
under a label, one group of bars per task.

    python sim_eval/compare_sources.py --n 100 --out out/sources.png --title "ACT, N = 100" \\
        "predicted, chunks=sim_eval/results/data_scaling/predicted-snap-act-epochs7.5.json" \\
        "rigid, chunks=sim_eval/results/data_scaling/predicted-rigid-act.json" ...

Per label and task: the policy's successes at N under the results' contact-force limit (bars) and
by the task rule alone (outlines), and the plan-following baseline of the same pipeline on the
same seeds (a black tick over the bar: what the source's own plans achieve there). Tasks a result
lacks are left out of its label; the JSON beside --out holds the rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `sim_eval` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from egoman_robot.atomic_write import atomic_path
from egoman_robot.errors import EgomanError, exit_code
from egoman_robot.output_paths import check_paths
from sim_eval.compare_evaluations import labelled, save_bars, success_bars


def read_rows(label: str, path: Path, n: int) -> list[dict]:
    """One row per task of a data_scaling.py result that has a policy at N."""
    try:
        result = json.loads(path.read_text())
        rows = []
        for task, entry in result["tasks"].items():
            policy = entry["policies"].get(str(n))
            if policy is None:
                continue
            rows.append({"label": label, "task": task, "file": str(path), "n": n, "episodes": policy["episodes"],
                         "successes": policy["successes"], "task_successes": policy["task_successes"],
                         "mean_peak_n": policy["mean_peak_n"], "max_peak_n": policy["max_peak_n"],
                         "baseline_successes": entry["baseline"]["successes"],
                         "baseline_episodes": entry["baseline"]["episodes"],
                         "max_contact_n": result["max_contact_n"], "inference": result.get("inference") or {}})
    except OSError as exc:
        raise EgomanError(f"{path}: cannot be read ({exc.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, AttributeError) as exc:
        raise EgomanError(f"{path}: not a data_scaling.py result ({type(exc).__name__}: {exc})") from None
    if not rows:
        raise EgomanError(f"{path}: no policy trained on N = {n} episodes in it")
    return rows


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_tasks, n_labels = len({r["task"] for r in rows}), len({r["label"] for r in rows})
    fig, ax = plt.subplots(figsize=(max(6.0, 0.3 * n_tasks * n_labels + 2.5), 3.6))
    tasks, width, xs = success_bars(ax, rows, "task", fontsize=6)
    for row, x in zip(rows, xs):  # the source's own plan-following baseline over its bar
        ax.plot([x - width * 0.45, x + width * 0.45], [row["baseline_successes"]] * 2, color="black", lw=1.2)
    ax.set_xticks(range(len(tasks)), tasks, fontsize=8)
    ax.set_ylabel("successes (force-limited; outline: task rule;\nblack: the source's plan-following baseline)",
                  fontsize=7)
    save_bars(fig, ax, path, title, max(max(r["episodes"], r["baseline_episodes"]) for r in rows))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", nargs="+", type=labelled("RESULTS.json"), metavar="LABEL=RESULTS.json")
    p.add_argument("--n", type=int, default=100, help="the training set size compared (default 100)")
    p.add_argument("--out", type=Path, required=True, help="the plot (.png); the rows go beside it as .json")
    p.add_argument("--title", default="training data sources")
    args = p.parse_args(argv)
    if args.out.suffix != ".png":
        raise EgomanError(f"--out {args.out}: must end in .png")
    if args.n < 1:
        raise EgomanError(f"--n {args.n}: must be a positive number of episodes")
    table = args.out.with_suffix(".json")
    check_paths({"--out": (args.out, "file"), "--out (its table)": (table, "file")},
                {f"results {label}": path for label, path in args.results})
    rows = [row for label, path in args.results for row in read_rows(label, path, args.n)]
    for r in rows:
        print(f"{r['label']:<28} {r['task']:<13} {r['successes']:>2}/{r['episodes']} force-limited "
              f"({r['task_successes']} by the task rule), peak mean {r['mean_peak_n']} / max {r['max_peak_n']} N; "
              f"baseline {r['baseline_successes']}/{r['baseline_episodes']}")
    with atomic_path(table) as tmp:
        tmp.write_text(json.dumps({"title": args.title, "n": args.n, "rows": rows}, indent=1))
    with atomic_path(args.out) as tmp:
        plot(rows, tmp, args.title)
    print(f"wrote {args.out} and {table}")


if __name__ == "__main__":
    sys.exit(exit_code(Path(sys.argv[0]).name, main))
