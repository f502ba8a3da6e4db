"""Every file reader on hostile files (issue 14): byte and structure mutations of real files,
drawn by hypothesis from sim_eval/fuzz_cases.py (the generators fuzz_readers.py runs 10 000+
times). Each example is read, or refused with a one-line EgomanError, never a crash, within its
reader's time bound and under MEMORY_BOUND of traced allocations and peak-RSS growth.

Derandomized (the same examples on every run, in CI too) and sized to about a minute here."""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

FUZZ_CASES = Path(__file__).resolve().parents[2] / "sim_eval" / "fuzz_cases.py"
MEMORY_BOUND = 1 << 30  # bytes: a reader may allocate no more than this on any hostile file

# Examples per reader: the pickle readers most (the 15.9 GB case was a pickle), the checkpoint
# fewest (an accepted one builds the model, about a second).
EXAMPLES = {"prediction_bytes": 150, "prediction_structure": 60, "past_motion": 60, "intrinsics": 60,
            "calibration": 30, "robot": 30, "plan": 60, "checkpoint": 12, "journal": 60, "info": 50, "image": 30}


def _load_cases():
    spec = importlib.util.spec_from_file_location("fuzz_cases", FUZZ_CASES)
    module = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_cases"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


fc = _load_cases()


@pytest.fixture(scope="module", autouse=True)
def warm(egoman_examples_dir):
    """Imports and seeds made before any example is timed (skips without the official examples)."""
    fc.warm_up()


def test_every_reader_is_fuzzed():
    assert set(EXAMPLES) == set(fc.READERS)


def test_unmutated_seeds_are_read():
    for reader in fc.READERS:
        with tempfile.TemporaryDirectory() as folder:
            outcome = fc.run_case(fc._seed_case(reader), Path(folder))
        assert outcome.status == "ok", f"{reader}: {outcome.message}"


def _check(reader: str, rng) -> None:
    case = fc.make_case(reader, rng)
    with tempfile.TemporaryDirectory() as folder:
        outcome = fc.run_case(case, Path(folder))
    what = f"{reader}, {case.kind}"
    assert outcome.status != "crash", f"{what}: crashed\n{outcome.traceback}"
    if outcome.status == "refused":
        assert outcome.message and "\n" not in outcome.message, f"{what}: not one line: {outcome.message!r}"
        assert "Traceback" not in outcome.message
    bound = fc.READERS[reader].time_bound_s
    assert outcome.seconds < bound, f"{what}: {outcome.status} after {outcome.seconds:.2f} s (bound {bound} s)"
    assert outcome.traced_peak_bytes < MEMORY_BOUND, f"{what}: traced peak {outcome.traced_peak_bytes / 1e6:.0f} MB"
    assert outcome.rss_growth_bytes < MEMORY_BOUND, f"{what}: peak RSS grew {outcome.rss_growth_bytes / 1e6:.0f} MB"


@pytest.mark.parametrize("reader", sorted(EXAMPLES))
def test_reader_reads_or_refuses_in_one_line(reader):
    @settings(max_examples=EXAMPLES[reader], deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(st.randoms(use_true_random=False))
    def run(rng):
        _check(reader, rng)

    run()


def test_pickle_byte_mutations_stay_small_in_a_fresh_process(tmp_path):
    """The bound on the real thing: peak RSS of a fresh interpreter reading 40 byte-mutated
    prediction pickles (seeded: the same 40 every run) grows less than MEMORY_BOUND over its start."""
    import subprocess

    script = f"""
import random, resource, sys, tempfile
from pathlib import Path
sys.path.insert(0, {str(FUZZ_CASES.parent)!r})
import fuzz_cases as fc
fc.warm_up(["prediction_bytes"])
start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
worst = 0.0
for i in range(40):
    case = fc.make_case("prediction_bytes", random.Random(fc.seed_for(14, i)))
    with tempfile.TemporaryDirectory() as folder:
        outcome = fc.run_case(case, Path(folder), trace=False)
    assert outcome.status != "crash", (case.kind, outcome.message)
    worst = max(worst, outcome.seconds)
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - start) * 1024, worst)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    growth, worst = map(float, done.stdout.split())
    assert growth < MEMORY_BOUND and worst < fc.READERS["prediction_bytes"].time_bound_s
