"""Every figure of the throughput and latency goals in one table (`make bench`).

    python sim_eval/benchmarks/bench_all.py [--episodes 8] [--repeats 3] [--skip export,...]
        [--out sim_eval/results/bench.json]

Runs each benchmark in its own process (each writes its JSON under sim_eval/results/ and prints
its details), then prints one row per goal: today's figure, the baseline measured in the same
run where there is one (the settings before issue 15, or importing the job before refusing),
their ratio, and the goal. Ratios hold on a loaded machine; absolute seconds do not.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from egoman_robot.atomic_write import atomic_write

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"
PARTS = ("predictor", "retarget", "export", "cli", "demo")
DEMO = ["retarget", "--intent", "open cabinet"]  # what `make demo` runs (its outputs go to a temporary folder)


def _run(argv: list[str]) -> float:
    start = time.perf_counter()
    print(f"\n$ {' '.join(argv)}", flush=True)
    subprocess.run(argv, check=True)
    return time.perf_counter() - start


def _load(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def predictor_rows() -> list[dict]:
    d = _load("bench_predictor.json")
    seconds = d["seconds"]
    now = seconds["full: whole prediction"]
    base = next(v for k, v in seconds.items() if k.startswith("full: whole prediction, the official"))
    rows = [{"figure": f"predict K={d['samples']} ({d['steps']} {d['solver']} steps, {d['threads']} thread), s",
             "now": now, "baseline": base, "goal": "<= 1", "met": now <= 1.0}]
    if "load the checkpoint, a fresh process" in seconds:
        rows.append({"figure": "  load the predictor, a fresh process (baseline: meta-device check), s",
                     "now": seconds["load the checkpoint, a fresh process"],
                     "baseline": next(v for k, v in seconds.items() if k.startswith("load") and "(baseline)" in k),
                     "goal": "-", "met": None})
    return rows


def retarget_rows() -> list[dict]:
    rows = []
    for name, d in _load("bench_retarget.json")["predictions"].items():
        new, legacy = d["new"], d["legacy"]
        rows.append({"figure": f"planning CPU / motion time, {name.split('_result')[0]} (K={new['samples']})",
                     "now": new["cpu_ratio"], "baseline": legacy["cpu_ratio"], "goal": "<= 0.01",
                     "met": new["cpu_ratio"] <= 0.01})
        rows.append({"figure": f"  IK steps within 1 cm / 5 deg, {name.split('_result')[0]}",
                     "now": new["accuracy_all"]["within_1cm_5deg"], "baseline": legacy["accuracy_all"]["within_1cm_5deg"],
                     "goal": "unchanged",
                     "met": new["accuracy_all"]["within_1cm_5deg"] >= legacy["accuracy_all"]["within_1cm_5deg"] - 1e-3})
    return rows


def export_rows() -> list[dict]:
    d = _load("bench_export.json")
    by = {r["configuration"]: r for r in d["rows"]}
    now = by["default"]["per_hour_per_core"]
    before = next((r for name, r in by.items() if name.startswith("before issue 15")), None)
    return [{"figure": f"export, successful episodes / h / core ({d['task']}, 3 cameras 128x128)", "now": now,
             "baseline": before["per_hour_per_core"] if before else None, "goal": ">= 1000", "met": now >= 1000}]


def cli_rows() -> list[dict]:
    import statistics

    d = _load("bench_cli.json")
    refusals = [r["seconds"] for r in d["rows"]]
    imports = [r["job_import_s"] for r in d["rows"] if r["job_import_s"] == r["job_import_s"]]  # not NaN
    return [{"figure": f"CLI refusal, median of {len(refusals)} (baseline: importing the job first), s",
             "now": statistics.median(refusals), "baseline": statistics.median(imports) if imports else None,
             "goal": "< 1", "met": max(refusals) < 1.0}]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=8, help="successful episodes per export configuration")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip", default="", help=f"parts to leave out, of {', '.join(PARTS)}")
    p.add_argument("--out", type=Path, default=RESULTS / "bench.json")
    args = p.parse_args()
    skip = {s for s in args.skip.split(",") if s}
    if skip - set(PARTS):
        p.error(f"--skip: unknown part {sorted(skip - set(PARTS))[0]!r}; parts: {', '.join(PARTS)}")
    py, rows, wall = sys.executable, [], {}
    if "predictor" not in skip:
        wall["predictor"] = _run([py, str(HERE / "bench_predictor.py"), "--repeats", str(args.repeats)])
        rows += predictor_rows()
    if "retarget" not in skip:
        wall["retarget"] = _run([py, str(HERE / "bench_retarget.py"), "--repeats", str(args.repeats)])
        rows += retarget_rows()
    if "export" not in skip:
        wall["export"] = _run([py, str(HERE / "bench_export.py"), "--episodes", str(args.episodes)])
        rows += export_rows()
    if "cli" not in skip:
        wall["cli"] = _run([py, str(HERE / "bench_cli.py"), "--repeats", str(args.repeats)])
        rows += cli_rows()
    if "demo" not in skip:
        with tempfile.TemporaryDirectory() as tmp:
            demo = [py, "-m", "egoman_robot.cli.main", *DEMO, "--out", f"{tmp}/open_cabinet",
                    "--rerun", f"{tmp}/open_cabinet.rrd"]
            times = [_run(demo) for _ in range(max(1, min(args.repeats, 2)))]
        rows.append({"figure": "make demo once set up (predict, plan, roll out, video, recordings), s",
                     "now": min(times), "baseline": None, "goal": "<= 10", "met": min(times) <= 10.0})
    print(f"\n{'figure':78s} {'now':>9s} {'baseline':>9s} {'ratio':>7s} {'goal':>9s}  met")
    for r in rows:
        base = r["baseline"]
        print(f"{r['figure']:78s} {r['now']:>9.3g} "
              + (f"{base:>9.3g} {r['now'] / base:>7.2f}" if base else f"{'-':>9s} {'-':>7s}")
              + f" {r['goal']:>9s}  {'-' if r['met'] is None else 'yes' if r['met'] else 'no'}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out) as fh:
        fh.write((json.dumps({"rows": rows, "wall_s": wall, "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())},
                             indent=1) + "\n").encode())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
