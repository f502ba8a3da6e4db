"""Fuzz every file reader outside pytest: the generators of sim_eval/fuzz_cases.py (those
tests/fuzz/test_fuzz_readers.py draws through hypothesis) over many cases, in worker processes.

    python sim_eval/fuzz_readers.py [--cases 10000] [--seed 0] [--readers plan,robot,...]
        [--workers 1] [--out out/fuzz_readers]

Case i goes to reader i mod (number of readers), seeded by (--seed, i): a run is reproducible,
and `--seed S --cases N` always makes the same N cases. A worker process generates each case,
writes it to a fresh folder and reads it, timing the read and measuring its memory
(tracemalloc's peak for the readers it sees, and the growth of the worker's peak RSS, which
catches what tracemalloc does not: torch's allocations). A crash, any exception other than an
EgomanError, a worker that dies or a case that runs past --timeout, is saved under
OUT/crashes/<reader>-<i>/ (the case's files, what was done, the traceback) for reproduction.

At the end, per reader: cases, read, refused, crashes, the slowest refusal and read, the
largest traced peak and RSS growth; and the whole run's figures (also in OUT/summary.json).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import random
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `sim_eval` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_eval import fuzz_cases as fc


def _worker(conn, warm: list[str]) -> None:
    """Read (index, reader, seed) requests; answer each with its outcome."""
    fc.warm_up(warm)
    conn.send("ready")
    while True:
        request = conn.recv()
        if request is None:
            return
        index, reader, seed = request
        case = fc.make_case(reader, random.Random(seed))
        with tempfile.TemporaryDirectory(prefix="fuzz-case-") as folder:
            outcome = fc.run_case(case, Path(folder))
        conn.send((index, case.kind, outcome))


def _save_crash(out: Path, index: int, reader: str, seed: int, message: str, traceback: str) -> Path:
    """The case (made again from its seed), what was done, and the traceback."""
    case = fc.make_case(reader, random.Random(seed))
    folder = out / "crashes" / f"{reader}-{index}"
    folder.mkdir(parents=True, exist_ok=True)
    case.write(folder / "files")
    (folder / "case.json").write_text(json.dumps({"reader": reader, "index": index, "seed": seed, "kind": case.kind,
                                                  "message": message}, indent=1))
    (folder / "traceback.txt").write_text(traceback or message)
    return folder


class _Worker:
    def __init__(self, ctx, warm: list[str]) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker, args=(child, warm), daemon=True)
        self.process.start()
        child.close()
        if not self.conn.poll(600) or self.conn.recv() != "ready":
            raise RuntimeError("a fuzz worker did not start")
        self.busy: tuple[int, str, int, float] | None = None  # index, reader, seed, started

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(5)
        if self.process.is_alive():
            self.process.kill()


def _fmt_mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=10_000, help="cases in all, spread over the readers (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--readers", default=",".join(fc.READERS), help="comma-separated readers (default: all)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds before a case counts as a hang")
    parser.add_argument("--out", type=Path, default=Path("out/fuzz_readers"))
    args = parser.parse_args(argv)
    readers = [r for r in args.readers.split(",") if r]
    if unknown := [r for r in readers if r not in fc.READERS]:
        parser.error(f"unknown readers {unknown}; known: {', '.join(fc.READERS)}")
    args.out.mkdir(parents=True, exist_ok=True)

    ctx = mp.get_context("spawn")  # fresh interpreters: no state shared with this one
    workers = [_Worker(ctx, readers) for _ in range(max(1, args.workers))]
    tallies = {r: fc.Tally() for r in readers}
    pending = [(i, readers[i % len(readers)], fc.seed_for(args.seed, i)) for i in range(args.cases)]
    pending.reverse()
    done, start, last_report = 0, time.perf_counter(), 0.0
    print(f"fuzzing {len(readers)} readers with {args.cases} cases (seed {args.seed}, {len(workers)} worker(s))", flush=True)
    while done < args.cases:
        for k, w in enumerate(workers):
            if w.busy is None and pending:
                index, reader, seed = pending.pop()
                w.conn.send((index, reader, seed))
                w.busy = (index, reader, seed, time.perf_counter())
            if w.busy is None:
                continue
            index, reader, seed, started = w.busy
            died = not w.process.is_alive()
            if not died and w.conn.poll(0.01):
                try:
                    got_index, kind, outcome = w.conn.recv()
                except EOFError:
                    died = True
                else:
                    tallies[reader].add(kind, outcome)
                    if outcome.status == "crash":
                        saved = _save_crash(args.out, index, reader, seed, outcome.message, outcome.traceback)
                        print(f"  CRASH {reader} case {index}: {kind}: {outcome.message[:200]} (saved in {saved})", flush=True)
                    w.busy, done = None, done + 1
                    continue
            hung = time.perf_counter() - started > args.timeout
            if died or hung:
                why = f"the worker died (exit code {w.process.exitcode})" if died else f"no answer after {args.timeout:.0f} s"
                case = fc.make_case(reader, random.Random(seed))
                tallies[reader].add(case.kind, fc.Outcome("crash", time.perf_counter() - started, why))
                saved = _save_crash(args.out, index, reader, seed, why, "")
                print(f"  CRASH {reader} case {index}: {case.kind}: {why} (saved in {saved})", flush=True)
                w.process.kill()
                workers[k] = _Worker(ctx, readers)
                done += 1
        now = time.perf_counter()
        if now - last_report > 30 or done == args.cases:
            rate = done / (now - start) if now > start else 0.0
            print(f"[{time.strftime('%H:%M:%S')}] {done}/{args.cases} cases ({rate:.1f}/s), "
                  f"{sum(len(t.crashes) for t in tallies.values())} crashes", flush=True)
            last_report = now
    for w in workers:
        w.stop()
    elapsed = time.perf_counter() - start
    return _report(tallies, args, elapsed)


def _report(tallies: dict[str, fc.Tally], args: argparse.Namespace, elapsed: float) -> int:
    print(f"\n{'reader':<22}{'cases':>7}{'read':>7}{'refused':>9}{'crashes':>9}  {'slowest refusal':>16}  "
          f"{'slowest read':>13}  {'traced peak':>12}  {'RSS growth':>11}")
    for reader, t in tallies.items():
        print(f"{reader:<22}{t.cases:>7}{t.ok:>7}{t.refused:>9}{len(t.crashes):>9}  {t.slowest_refusal[0]:>14.3f} s  "
              f"{t.slowest_read[0]:>11.3f} s  {_fmt_mb(t.max_traced[0]):>12}  {_fmt_mb(t.max_rss_growth[0]):>11}")
    everything = fc.Tally()
    for t in tallies.values():
        everything.cases += t.cases
        everything.ok += t.ok
        everything.refused += t.refused
        everything.crashes += t.crashes
        everything.slowest_refusal = max(everything.slowest_refusal, t.slowest_refusal)
        everything.slowest_read = max(everything.slowest_read, t.slowest_read)
        everything.max_traced = max(everything.max_traced, t.max_traced)
        everything.max_rss_growth = max(everything.max_rss_growth, t.max_rss_growth)
    slow_reader = next(r for r, t in tallies.items() if t.slowest_refusal == everything.slowest_refusal)
    mem_reader = next(r for r, t in tallies.items() if t.max_traced == everything.max_traced)
    print(f"\n{everything.cases} cases in {elapsed:.0f} s ({everything.cases / elapsed:.1f}/s): {everything.ok} read, "
          f"{everything.refused} refused, {len(everything.crashes)} crashes")
    print(f"slowest refusal: {everything.slowest_refusal[0]:.3f} s ({slow_reader}: {everything.slowest_refusal[1][:120]})")
    print(f"slowest read: {everything.slowest_read[0]:.3f} s ({everything.slowest_read[1][:120]})")
    print(f"largest traced peak: {_fmt_mb(everything.max_traced[0])} ({mem_reader}: {everything.max_traced[1][:120]})")
    print(f"largest growth of a worker's peak RSS in one case: {_fmt_mb(everything.max_rss_growth[0])} "
          f"({everything.max_rss_growth[1][:120]})")
    summary = {"cases": args.cases, "seed": args.seed, "seconds": round(elapsed, 1),
               "readers": {r: {"cases": t.cases, "read": t.ok, "refused": t.refused, "crashes": t.crashes,
                               "slowest_refusal_s": round(t.slowest_refusal[0], 4), "slowest_refusal": t.slowest_refusal[1],
                               "slowest_read_s": round(t.slowest_read[0], 4),
                               "max_traced_bytes": t.max_traced[0], "max_rss_growth_bytes": t.max_rss_growth[0]}
                           for r, t in tallies.items()}}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(f"wrote {args.out / 'summary.json'}")
    return 1 if everything.crashes else 0


if __name__ == "__main__":
    sys.exit(main())
