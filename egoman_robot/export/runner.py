"""An export run: attempts handed to workers, results written in attempt order, a report.

Attempt i builds the scene of seed `first_seed + i`. Attempts go out in order, never more than
the free workers and never more than could still be needed (successes so far plus attempts in
flight stay at or below the episodes asked for), and results are written in attempt order. So
the dataset holds the first N successful attempts, the same ones whatever the number of
workers, and `--resume` continues at the first attempt the journal lacks.

Workers are Ray tasks (a local instance, or a cluster joined with `ray_address`), one
simulator per worker process; `workers=0` runs the attempts in this process. A Ray worker
that crashes, or runs past `episode_timeout_s` (it is killed), costs that attempt, not the run.
"""

from __future__ import annotations

import logging
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from egoman_robot.compose.recording import stride_for
from egoman_robot.errors import EgomanError
from egoman_robot.export.frames import dataset_features
from egoman_robot.export.generate import check_source, close_worker_cache, generate_episode, kitchen_target
from egoman_robot.export.journal import failure_category
from egoman_robot.export.settings import EpisodeResult, EpisodeSpec, ExportSettings, RunConfig
from egoman_robot.export.writer import DatasetWriter
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import TASKS
from egoman_robot.stop_signals import stop_requested

STAGES = ("predict", "plan", "simulate", "render")  # measured in the workers; "encode" in the writer


WORKER_NICENESS = 0  # added to the niceness a local instance's workers inherit: the driver's (Ray's default: 15)
RAY_CONNECT_TIMEOUT_S = 5.0  # s a Ray cluster's port may take to answer; a whole join twice that


@dataclass
class ExportReport:
    path: Path
    episodes: int  # in the dataset now
    new_episodes: int
    frames: int  # new frames
    attempts: int  # made by this run
    failures: list[dict]  # this run's failed attempts: attempt, seed, reason
    stage_s: dict[str, float]  # summed over workers
    wall_s: float
    cores: int
    commits: int
    interrupted: bool = False

    @property
    def per_hour_per_core(self) -> float:
        return self.new_episodes / max(self.wall_s, 1e-9) * 3600.0 / max(self.cores, 1)

    def failure_counts(self) -> dict[str, int]:
        return dict(Counter(failure_category(f["reason"]) for f in self.failures))

    def lines(self) -> list[str]:
        fails = ", ".join(f"{n} {why}" for why, n in self.failure_counts().items())
        busy = sum(self.stage_s.values())
        shares = ", ".join(f"{k} {v:.1f} s ({100 * v / busy:.0f}%)" for k, v in self.stage_s.items()) if busy else "-"
        return [
            f"dataset {self.path}: {self.episodes} episodes ({self.new_episodes} new, {self.frames} new frames)",
            f"  attempts {self.attempts}, failed {len(self.failures)}" + (f" ({fails})" if fails else ""),
            f"  stage times, summed over workers: {shares}",
            f"  wall {self.wall_s:.1f} s on {self.cores} core(s): {self.per_hour_per_core:.0f} successful episodes "
            f"per hour per core; {self.commits} commit(s)",
        ]


def _failed(spec: EpisodeSpec, reason: str) -> EpisodeResult:
    return EpisodeResult(spec.attempt, spec.seed, False, reason, target=spec.target)


class InlineExecutor:
    """Attempts one at a time in this process (no timeout: nothing could stop a hung one)."""

    capacity = 1

    def __init__(self, settings: ExportSettings) -> None:
        self.settings = settings
        self.queue: list[EpisodeSpec] = []

    def submit(self, spec: EpisodeSpec) -> None:
        self.queue.append(spec)

    def wait(self) -> list[EpisodeResult]:
        spec = self.queue.pop(0)
        try:
            return [generate_episode(self.settings, spec)]
        except EgomanError as exc:
            return [_failed(spec, f"error: {exc}")]
        except Exception as exc:  # one bad episode costs that episode
            return [_failed(spec, f"error: {type(exc).__name__}: {exc}")]

    def shutdown(self) -> None:
        close_worker_cache()


def _cluster_endpoint(address: str) -> tuple[str, int]:
    """The HOST, PORT a Ray address names; "auto": the cluster `ray start` recorded on this machine."""
    if address == "auto":
        recorded = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
        try:
            address = recorded.read_text().strip()
        except OSError:
            raise EgomanError("no Ray cluster was started on this machine (ray start --head)") from None
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise EgomanError(f"a Ray address is HOST:PORT or auto, not {address!r}")
    return host, int(port)


_JOIN_PROBE = ("import logging, sys, ray; ray.init(address=sys.argv[1], log_to_driver=False, "
               "logging_level=logging.ERROR); ray.shutdown()")


def check_reachable(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Refuse a Ray address that no cluster answers at within about timeout_s: first the port
    (an unreachable host), then a join from a child process that is killed at the deadline (Ray
    itself retries for 20 s or more before it gives up)."""
    host, port = _cluster_endpoint(address)
    start = time.monotonic()
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise EgomanError(f"could not join Ray at {address}: nothing answers at {host}:{port} "
                          f"({exc.strerror or type(exc).__name__})") from None
    try:
        subprocess.run([sys.executable, "-c", _JOIN_PROBE, address], capture_output=True, text=True, check=True,
                       timeout=max(1.0, 2 * timeout_s - (time.monotonic() - start)))
    except subprocess.TimeoutExpired:
        raise EgomanError(f"could not join Ray at {address}: no Ray cluster answered at {host}:{port} within "
                          f"{2 * timeout_s:g} s") from None
    except subprocess.CalledProcessError as exc:
        reason = (exc.stderr.strip().splitlines() or ["the join failed"])[-1]
        raise EgomanError(f"could not join Ray at {address}: {reason[:200]}") from None


class RayExecutor:
    def __init__(self, settings: ExportSettings, workers: int | None, address: str | None, timeout_s: float) -> None:
        import ray

        self.ray = ray
        try:
            if address:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
                self.capacity = workers or int(ray.cluster_resources().get("CPU", 1))
            else:
                self.capacity = workers or 1
                # "local": a new instance of our own, whatever RAY_ADDRESS or a stopped `ray start` left behind.
                # Workers at the driver's priority: Ray's default (nice 15) starves them of CPU beside any
                # busy process, the driver's own encoding included.
                ray.init(address="local", num_cpus=self.capacity, include_dashboard=False, log_to_driver=False,
                         logging_level=logging.WARNING, _system_config={"worker_niceness": WORKER_NICENESS})
        except Exception as exc:  # Ray's own errors vary (ConnectionError, RuntimeError, ...)
            raise EgomanError(f"could not {'join Ray at ' + address if address else 'start Ray'}: "
                              f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
        self.remote = ray.remote(num_cpus=1, max_retries=0)(generate_episode)
        self.settings = ray.put(settings)
        self.timeout_s = timeout_s
        self.running: dict = {}  # object ref -> (spec, submitted at)

    def submit(self, spec: EpisodeSpec) -> None:
        self.running[self.remote.remote(self.settings, spec)] = (spec, time.monotonic())

    def wait(self) -> list[EpisodeResult]:
        ready, _ = self.ray.wait(list(self.running), num_returns=1, timeout=1.0)
        results = []
        for ref in ready:
            spec, _ = self.running.pop(ref)
            results.append(self._get(ref, spec))
        now = time.monotonic()
        for ref, (spec, started) in list(self.running.items()):
            if now - started > self.timeout_s:
                self.ray.cancel(ref, force=True)  # kills the worker process; Ray starts a fresh one
                del self.running[ref]
                results.append(_failed(spec, f"timeout: no result after {self.timeout_s:.0f} s (worker killed)"))
        return results

    def _get(self, ref, spec: EpisodeSpec) -> EpisodeResult:
        from ray.exceptions import RayTaskError, WorkerCrashedError

        try:
            return self.ray.get(ref)
        except WorkerCrashedError:
            return _failed(spec, "worker crashed: the process died during the episode")
        except RayTaskError as exc:
            cause = exc.cause if exc.cause is not None else exc
            return _failed(spec, f"error: {type(cause).__name__}: {str(cause).splitlines()[0] if str(cause) else ''}")
        except self.ray.exceptions.RayError as exc:
            return _failed(spec, f"worker crashed: {type(exc).__name__}")

    def shutdown(self) -> None:
        for ref in self.running:
            self.ray.cancel(ref, force=True)
        self.ray.shutdown()


@dataclass
class _Tally:
    """What this run's attempts came to."""

    attempts: int = 0
    failures: list[dict] = field(default_factory=list)
    stage_s: dict[str, float] = field(default_factory=lambda: {k: 0.0 for k in STAGES})

    def add(self, result: EpisodeResult) -> None:
        self.attempts += 1
        for stage, seconds in result.stage_s.items():
            self.stage_s[stage] = self.stage_s.get(stage, 0.0) + seconds
        if not result.success:
            self.failures.append({"attempt": result.attempt, "seed": result.seed, "reason": result.reason})


def _run_attempts(executor, writer: DatasetWriter, settings: ExportSettings, run: RunConfig, max_attempts: int,
                  done: dict[int, EpisodeResult], tally: _Tally, bar) -> None:
    """Keep the workers busy with the next attempts until the dataset could be complete."""
    next_attempt, in_flight = writer.next_attempt, set[int]()
    known = writer.episodes  # successes written or finished
    while True:
        while (known + len(in_flight) < run.episodes and len(in_flight) < executor.capacity
               and next_attempt < max_attempts):
            executor.submit(EpisodeSpec(next_attempt, settings.first_seed + next_attempt,
                                        kitchen_target(settings.task, next_attempt), run.inject_faults.get(next_attempt)))
            in_flight.add(next_attempt)
            next_attempt += 1
        if not in_flight:
            return
        for result in executor.wait():
            in_flight.discard(result.attempt)
            if stop_requested() and not result.success:
                continue  # it may have failed of the swallowed stop: not recorded, --resume runs it again
            done[result.attempt] = result
            tally.add(result)
            known += int(result.success)
            bar.update(int(result.success))
            bar.set_postfix_str(f"attempts {tally.attempts}, failed {len(tally.failures)}")
        if stop_requested():
            raise KeyboardInterrupt  # the stop arrived but was swallowed on its way (a library's handler)
        _drain(done, writer)
        if any(r.success for r in writer.pending) and time.monotonic() - writer.last_commit >= run.commit_every_s:
            writer.commit()


def export(settings: ExportSettings, run: RunConfig, out: Path, resume: bool = False, progress: bool = True,
           log=print) -> ExportReport:
    """Generate and write episodes until the dataset at `out` holds run.episodes."""
    if run.ray_address:
        check_reachable(run.ray_address)  # before anything else: a wrong address costs seconds, not minutes
    if settings.task not in TASKS:
        raise EgomanError(f"unknown task {settings.task!r}; known tasks: {', '.join(TASKS)}")
    stride_for(settings.fps, TASKS[settings.task].control_dt)  # a bad rate fails here, not in every attempt
    robot = load_robot(TASKS[settings.task].info.robot)
    features = dataset_features(robot, settings.cameras, settings.image_size)
    check_source(settings)
    t_start = time.perf_counter()
    max_attempts = run.max_attempts if run.max_attempts is not None else 3 * run.episodes + 10
    tally, interrupted, executor = _Tally(), False, None
    with DatasetWriter(out, settings, features, robot.name, resume=resume) as writer:
        start_episodes, start_attempts = writer.episodes, writer.next_attempt
        if start_episodes >= run.episodes:
            log(f"{out} already holds {start_episodes} episodes (asked for {run.episodes}): nothing to do")
        bar = _progress_bar(run.episodes, start_episodes, progress)
        done: dict[int, EpisodeResult] = {}  # finished, waiting for the attempts before them
        try:
            if start_episodes < run.episodes:
                executor = (InlineExecutor(settings) if run.workers == 0 else
                            RayExecutor(settings, run.workers, run.ray_address, run.episode_timeout_s))
                _run_attempts(executor, writer, settings, run, max_attempts, done, tally, bar)
                if writer.episodes < run.episodes:
                    log(f"stopped after {max_attempts} attempts with {writer.episodes}/{run.episodes} episodes "
                        f"(allow more attempts to go on)")
        except KeyboardInterrupt:
            interrupted = True
        finally:
            _drain(done, writer)  # results already here are kept, whatever stopped the loop
            bar.close()
            if executor is not None:
                executor.shutdown()
    # leaving the writer committed what was buffered (also after an exception or Ctrl-C)
    stage_s = {**tally.stage_s, "encode": writer.encode_s, "commit": writer.commit_s - writer.encode_s}
    frames = sum(a["frames"] for a in writer.journal["attempts"][start_attempts:])
    cores = executor.capacity if executor is not None else 1
    return ExportReport(writer.root, writer.committed_episodes, writer.committed_episodes - start_episodes, frames,
                        tally.attempts, tally.failures, stage_s, time.perf_counter() - t_start, cores, writer.commits,
                        interrupted)


def _drain(done: dict[int, EpisodeResult], writer: DatasetWriter) -> None:
    """Hand the writer the finished results that continue its attempt sequence."""
    while writer.next_attempt in done:
        writer.add(done.pop(writer.next_attempt))


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="episode", desc="export", disable=not enabled, dynamic_ncols=True)
