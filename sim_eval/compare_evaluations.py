"""Policy evaluations side by side: a table and a bar plot of evaluate_policy.py results (its
eval.json files), each under a label, grouped by the evaluation seeds.

    python sim_eval/compare_evaluations.py --out out/levers.png --title "open-drawer, vision ACT" \\
        "6000 steps=out/.../act/n100/eval.json" "12000 steps=out/.../eval.json" ...

Per evaluation: successes under its contact-force limit and by the task rule alone, of its
episodes, and the mean and maximum peak contact force. The plot's bars are the force-limited
successes (the task rule's as outlines), one group per seed set; the JSON beside --out holds the
rows and each evaluation's per-episode results.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from egoman_robot.atomic_write import atomic_path
from egoman_robot.errors import EgomanError, exit_code
from egoman_robot.output_paths import check_paths


def read_evaluation(label: str, path: Path) -> dict:
    """The row of one evaluation (evaluate_policy.py's eval.json)."""
    try:
        result = json.loads(path.read_text())
        episodes = result["policy_episodes"]
        row = {"label": label, "file": str(path), "seeds": f"{result['seeds'][0]}..{result['seeds'][-1]}",
               "episodes": len(episodes), "successes": int(result["policy_successes"]),
               "task_successes": int(result["policy_task_successes"]),
               "mean_peak_n": result["policy_mean_peak_contact_n"], "max_peak_n": result["policy_max_peak_contact_n"],
               "max_contact_n": result["max_contact_n"], "inference": result.get("inference") or {},
               "per_episode": [{"seed": e["seed"], "success": e["success"], "task_success": e["task_success"],
                                "peak_contact_n": e["peak_contact_force_n"]} for e in episodes]}
    except OSError as exc:
        raise EgomanError(f"{path}: cannot be read ({exc.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, IndexError, TypeError, ValueError) as exc:
        raise EgomanError(f"{path}: not an evaluate_policy.py result ({type(exc).__name__}: {exc})") from None
    return row


def labelled(what: str) -> Callable[[str], tuple[str, Path]]:
    """An argparse type for LABEL=PATH arguments; `what` names the file in its error."""
    def parse(text: str) -> tuple[str, Path]:
        label, sep, path = text.partition("=")
        if not sep or not label or not path:
            raise argparse.ArgumentTypeError(f"must be LABEL={what}, not {text!r}")
        return label, Path(path)
    return parse


def success_bars(ax, rows: list[dict], group_key: str, fontsize: float = 7) -> tuple[list[str], float, list[float]]:
    """One bar per row: its force-limited successes (filled, the label's colour) and its task-rule
    successes (outline), grouped by row[group_key] along x, one colour per label. Returns the
    groups in order, the bar width and each row's bar centre."""
    groups = list(dict.fromkeys(r[group_key] for r in rows))
    labels = list(dict.fromkeys(r["label"] for r in rows))
    width = 0.8 / len(labels)
    xs, legend = [], set()
    for row in rows:
        k, g = labels.index(row["label"]), groups.index(row[group_key])
        x = g + (k - (len(labels) - 1) / 2) * width
        xs.append(x)
        ax.bar(x, row["task_successes"], width * 0.9, fill=False, edgecolor=f"C{k}")
        ax.bar(x, row["successes"], width * 0.9, color=f"C{k}", label=None if row["label"] in legend else row["label"])
        legend.add(row["label"])
        ax.text(x, row["successes"] + 0.2, str(row["successes"]), ha="center", fontsize=fontsize)
    return groups, width, xs


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_sets, n_labels = len({r["seeds"] for r in rows}), len({r["label"] for r in rows})
    fig, ax = plt.subplots(figsize=(max(5.0, 0.8 * n_sets * n_labels + 2), 3.6))
    seed_sets, _, _ = success_bars(ax, rows, "seeds")
    ax.set_xticks(range(len(seed_sets)), [f"seeds {s}" for s in seed_sets])
    ax.set_ylabel("successes (force-limited; outline: task rule)")
    save_bars(fig, ax, path, title, max(r["episodes"] for r in rows))


def save_bars(fig, ax, path: Path, title: str, top: int) -> None:
    """The y range up to `top` episodes, the legend beside the bars, the title; saved and closed."""
    import matplotlib.pyplot as plt

    ax.set_ylim(0, top + 1)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("evaluations", nargs="+", type=labelled("EVAL.json"), metavar="LABEL=EVAL.json")
    p.add_argument("--out", type=Path, required=True, help="the plot (.png); the rows go beside it as .json")
    p.add_argument("--title", default="policy evaluations")
    args = p.parse_args(argv)
    if args.out.suffix != ".png":
        raise EgomanError(f"--out {args.out}: must end in .png")
    table = args.out.with_suffix(".json")
    check_paths({"--out": (args.out, "file"), "--out (its table)": (table, "file")},
                {f"evaluation {label}": path for label, path in args.evaluations})
    rows = [read_evaluation(label, path) for label, path in args.evaluations]
    for r in rows:
        print(f"{r['label']:<34} seeds {r['seeds']:<11} {r['successes']:>2}/{r['episodes']} force-limited "
              f"({r['task_successes']} by the task rule), peak mean {r['mean_peak_n']} / max {r['max_peak_n']} N")
    with atomic_path(table) as tmp:
        tmp.write_text(json.dumps({"title": args.title, "rows": rows}, indent=1))
    with atomic_path(args.out) as tmp:
        plot(rows, tmp, args.title)
    print(f"wrote {args.out} and {table}")


if __name__ == "__main__":
    sys.exit(exit_code(Path(sys.argv[0]).name, main))
