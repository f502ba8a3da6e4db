"""One export episode, start to end: scene -> prediction -> retarget and plan -> rollout -> frames.

Runs in a worker process (a Ray task) or inline. Each process keeps its simulators and its
predictor between episodes (`_worker_cache`): the task planned in and rolled out, with the robot
visible in every camera, and for the predictor a second instance that renders the person's view
(the robot hidden from the ego camera, as the predictor was trained).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

from egoman_robot.egoman.types import Prediction
from egoman_robot.episodes import EpisodeConfig, plan_for_task
from egoman_robot.errors import EgomanError
from egoman_robot.export.frames import EpisodeFrames, frames_from_rollout, stride_for
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import MUJOCO_TASKS, make_task
from egoman_robot.sim.render import PERSON_VIEW, RenderOptions
from egoman_robot.sim.rollout import RolloutConfig, rollout
from egoman_robot.timing.limits import JointLimits

SOURCES = ("model", "scripted", "file")
FAULTS = ("raise", "crash", "hang")  # injected by tests of the runner's fault handling


@dataclass(frozen=True)
class ExportSettings:
    """What every episode of one export shares (kept in the dataset; --resume checks it)."""

    task: str
    first_seed: int = 0  # attempt i builds the scene of seed first_seed + i
    source: str = "model"  # "model": the built-in predictor | "scripted" | "file": official predictions
    predictions: str | None = None  # source "file": an official prediction pickle, record (attempt mod count)
    checkpoint: str | None = None  # source "model": default the shipped checkpoint
    samples: int = 10  # K
    flow_steps: int = 150
    mode: str = "snap"  # retargeting: "snap" | "anchored" | "rigid"
    selection: str = "first"  # which sample runs: "first" clean plan, medoid first (fast), or "best" of all K
    fps: int = 20
    cameras: tuple[str, ...] = ("ego", "front", "wrist")
    image_size: tuple[int, int] = (128, 128)  # (height, width)
    robot_meshes: str = "visual"  # render the robot's "visual" or (faster) "collision" meshes
    settle_s: float = 1.0

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise EgomanError(f"source must be one of {', '.join(SOURCES)}, not {self.source!r}")
        if self.source == "file" and not self.predictions:
            raise EgomanError("source 'file' needs a predictions file")
        if self.mode not in ("snap", "anchored", "rigid"):
            raise EgomanError(f"mode must be snap, anchored or rigid, not {self.mode!r}")
        if self.selection not in ("first", "best"):
            raise EgomanError(f"sample selection must be first or best, not {self.selection!r}")
        if self.samples < 1 or self.flow_steps < 1:
            raise EgomanError("samples and flow steps must be at least 1")

    def to_json(self) -> dict:
        return {**self.__dict__, "cameras": list(self.cameras), "image_size": list(self.image_size)}

    @classmethod
    def from_json(cls, data: dict) -> "ExportSettings":
        return cls(**{**data, "cameras": tuple(data["cameras"]), "image_size": tuple(data["image_size"])})


@dataclass(frozen=True)
class EpisodeSpec:
    attempt: int  # position in the export's attempt sequence (the dataset keeps attempt order)
    seed: int  # scene seed; also seeds the predictor's sampling and the planner
    target: str | None = None  # a multi-object scene (the kitchen): the object this attempt acts on
    fault: str | None = None  # tests only: one of FAULTS


@dataclass
class EpisodeResult:
    attempt: int
    seed: int
    success: bool
    reason: str  # why not (empty on success)
    intent: str = ""
    target: str | None = None
    sample: int = -1  # the executed prediction sample
    progress: float = 0.0  # the task's variable at the end (door angle, travel, ...)
    peak_contact_force_n: float = 0.0
    stage_s: dict[str, float] = field(default_factory=dict)  # predict, plan, simulate, render
    frames: EpisodeFrames | None = None  # successful episodes only

    def record(self) -> dict:
        """JSON-able summary for the export journal (no frames)."""
        return {"attempt": self.attempt, "seed": self.seed, "success": self.success, "reason": self.reason,
                "intent": self.intent, "target": self.target, "sample": self.sample,
                "progress": round(self.progress, 4), "peak_contact_force_n": round(self.peak_contact_force_n, 1),
                "frames": len(self.frames) if self.frames is not None else 0,
                "stage_s": {k: round(v, 4) for k, v in self.stage_s.items()}}


def failure_category(reason: str) -> str:
    """What kind of failure a reason names: its text before the first ':' ("rollout failed", ...)."""
    return reason.split(":")[0]


_worker_cache: dict = {}  # per process: simulators, predictor, prediction file


def _cached(key, make):
    if key not in _worker_cache:
        _worker_cache[key] = make()
    return _worker_cache[key]


def close_worker_cache() -> None:
    """Close this process's simulators (their GL contexts) and forget the predictor."""
    for value in _worker_cache.values():
        if hasattr(value, "close"):
            value.close()
    _worker_cache.clear()


def _robot_task(settings: ExportSettings, target: str | None):
    """The task planned in and rolled out: the robot visible in every camera."""
    task = _cached(("task", settings.task, "robot"),
                   lambda: make_task(settings.task, render_options=RenderOptions(robot_meshes=settings.robot_meshes)))
    if target is not None:
        task.set_target(target)
    return task


def _person_task(settings: ExportSettings, target: str | None):
    """The same scene as the person sees it, for the predictor's input (the robot hidden in ego)."""
    task = _cached(("task", settings.task, "person"), lambda: make_task(settings.task, render_options=PERSON_VIEW))
    if target is not None:
        task.set_target(target)
    return task


def intent_for(task, prediction: Prediction | None) -> str:
    """The episode's task text: what the prediction was made for, else the task's own intent."""
    if prediction is not None and prediction.intent:
        return prediction.intent
    return task.info.intents[0]


def _predict(settings: ExportSettings, spec: EpisodeSpec) -> Prediction | None:
    if settings.source == "scripted":
        return None  # plan_for_task demonstrates the task itself
    if settings.source == "file":
        from egoman_robot.egoman.readers import read_predictions

        predictions = _cached(("predictions", settings.predictions), lambda: read_predictions(settings.predictions))
        return predictions[spec.attempt % len(predictions)]
    import torch

    from egoman_robot.predictor.predict import Predictor
    from egoman_robot.predictor.scene_input import scene_input

    torch.set_num_threads(1)  # one thread per worker process: many times faster than two here
    predictor = _cached(("predictor", settings.checkpoint), lambda: Predictor.load(settings.checkpoint))
    person_task = _person_task(settings, spec.target)
    query = scene_input(person_task, spec.seed, person_task.info.intents[0])
    return predictor.predict([query], settings.samples, settings.flow_steps, spec.seed)[0]


def _inject(fault: str | None) -> None:
    if fault == "raise":
        raise RuntimeError("injected fault")
    if fault == "crash":
        os._exit(3)  # the process dies as a segfaulting simulator would
    if fault == "hang":
        time.sleep(3600)


def generate_episode(settings: ExportSettings, spec: EpisodeSpec) -> EpisodeResult:
    """Make one episode. Expected failures (unplannable prediction, failed rollout) come back as
    a result with success False and a reason; anything else raises."""
    _inject(spec.fault)
    task = _robot_task(settings, spec.target)
    stage_s: dict[str, float] = {}
    result = EpisodeResult(spec.attempt, spec.seed, False, "", target=spec.target, stage_s=stage_s)

    t0 = time.perf_counter()
    prediction = _predict(settings, spec)
    stage_s["predict"] = time.perf_counter() - t0
    result.intent = intent_for(task, prediction)

    t0 = time.perf_counter()
    config = EpisodeConfig(mode=settings.mode, samples=settings.samples, selection=settings.selection)
    try:
        prediction, ranked = plan_for_task(task, spec.seed, config, prediction)
    except EgomanError as exc:
        stage_s["plan"] = time.perf_counter() - t0
        result.reason = f"unplannable: {exc}"
        return result
    stage_s["plan"] = time.perf_counter() - t0
    result.intent = intent_for(task, prediction)
    result.sample = ranked[0].sample

    stride = stride_for(settings.fps, task.control_dt)
    limits = JointLimits.from_spec(load_robot(task.info.robot))
    run = rollout(task, ranked[0].plan, limits, seed=spec.seed,
                  config=RolloutConfig(cameras=settings.cameras, image_size=settings.image_size, image_every=stride,
                                       settle_s=settings.settle_s))
    stage_s["simulate"] = run.wall_s - run.render_s
    stage_s["render"] = run.render_s
    result.progress, result.peak_contact_force_n = run.progress, run.peak_contact_force
    if not run.success:
        result.reason = f"rollout failed: {task.info.success_rule} not met (final {run.progress:.3f})"
        return result
    result.success = True
    result.frames = frames_from_rollout(run, stride)
    return result


def kitchen_target(task: str, attempt: int) -> str | None:
    """A multi-object scene acts on its objects in turn; single-object tasks have no target."""
    targets = getattr(MUJOCO_TASKS.get(task), "targets", None)
    return targets[attempt % len(targets)] if targets else None
