"""How fast the CLI refuses bad arguments, against importing the sub-command's job first.

    python sim_eval/benchmarks/bench_cli.py [--repeats 3] [--out sim_eval/results/bench_cli.json]

For each case of tests/cli/fast_refusals.py (every one an argument error, plus `--help`): the
wall time of the whole process (median of the repeats) and its peak memory; beside it, in the
same run, a process that only imports the sub-command's job module (`egoman_robot.cli.<name>_cmd`,
what every refusal cost while the jobs were imported before parsing). Prints a table and writes
it as JSON.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from egoman_robot.atomic_write import atomic_write
from egoman_robot.cli.main import COMMANDS

# The cases live with the tests; loaded by path (a dependency installs a package named `tests`).
_CASES_FILE = Path(__file__).resolve().parents[2] / "tests" / "cli" / "fast_refusals.py"
_spec = importlib.util.spec_from_file_location("fast_refusals", _CASES_FILE)
assert _spec is not None and _spec.loader is not None
fast_refusals = importlib.util.module_from_spec(_spec)
sys.modules["fast_refusals"] = fast_refusals  # dataclasses look their module up there
_spec.loader.exec_module(fast_refusals)
cases, import_cost, make_inputs, run_case = (fast_refusals.cases, fast_refusals.import_cost, fast_refusals.make_inputs,
                                             fast_refusals.run_case)

GOAL_S, GOAL_MB = 1.0, 1024.0  # the hardening issue's goal for every refusal


def _job_module(argv: list[str]) -> str | None:
    command = next((word for word in argv if word in COMMANDS), None)
    return None if command is None else f"egoman_robot.cli.{COMMANDS[command][0]}_cmd"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("sim_eval/results/bench_cli.json"))
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        make_inputs(folder)
        baselines: dict[str, tuple[float, float]] = {}
        for name, argv in cases(folder).items():
            runs = [run_case(argv, folder) for _ in range(args.repeats)]
            module = _job_module(argv)
            if module is not None and module not in baselines:
                costs = [import_cost(module, folder) for _ in range(args.repeats)]
                baselines[module] = (float(np.median([c[0] for c in costs])), max(c[1] for c in costs))
            base_s, base_mb = baselines.get(module, (float("nan"), float("nan"))) if module else (float("nan"),) * 2
            rows.append({"case": name, "code": runs[0].code, "seconds": float(np.median([r.seconds for r in runs])),
                         "peak_mb": max(r.peak_mb for r in runs), "job_import_s": base_s, "job_import_mb": base_mb})
    print(f"{'case':34s} {'exit':>4s} {'refusal s':>9s} {'MB':>6s} {'job import s':>12s} {'MB':>6s} {'ratio':>6s}")
    for r in rows:
        ratio = r["job_import_s"] / r["seconds"] if np.isfinite(r["job_import_s"]) else float("nan")
        print(f"{r['case']:34s} {r['code']:4d} {r['seconds']:9.2f} {r['peak_mb']:6.0f} {r['job_import_s']:12.2f} "
              f"{r['job_import_mb']:6.0f} {ratio:6.1f}")
    slowest = max(rows, key=lambda r: r["seconds"])
    largest = max(rows, key=lambda r: r["peak_mb"])
    summary = {"cases": len(rows), "slowest_s": slowest["seconds"], "slowest_case": slowest["case"],
               "largest_mb": largest["peak_mb"], "largest_case": largest["case"],
               "all_within_goal": all(r["seconds"] < GOAL_S and r["peak_mb"] < GOAL_MB for r in rows)}
    print(f"slowest refusal {summary['slowest_s']:.2f} s ({summary['slowest_case']}), largest {summary['largest_mb']:.0f} MB "
          f"({summary['largest_case']}); goal {GOAL_S:g} s and {GOAL_MB:g} MB: "
          + ("met by every case" if summary["all_within_goal"] else "NOT met"))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out) as fh:
        fh.write((json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n").encode())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
