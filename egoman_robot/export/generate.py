"""One export episode, start to end: scene -> prediction -> retarget and plan -> rollout -> frames.

Runs in a worker process (a Ray task) or inline. Each process keeps its simulators and its
predictor between episodes (`_worker_cache`): the task planned in and rolled out, with the robot
visible in every camera, and for the predictor a second instance that renders the person's view
(the robot hidden from the ego camera, as the predictor was trained).
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.episodes import EpisodeConfig, run_episode
from egoman_robot.compose.recording import stride_for
from egoman_robot.compose.scene_prediction import person_view_task
from egoman_robot.compose.target_noise import TargetNoise
from egoman_robot.egoman.types import Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.export.faults import inject
from egoman_robot.export.frames import frames_from_rollout
from egoman_robot.export.journal import ROLLOUT_FAILED
from egoman_robot.export.settings import EpisodeResult, EpisodeSpec, ExportSettings
from egoman_robot.predictor.sampling import SamplingConfig
from egoman_robot.sim.registry import TASKS, make_task
from egoman_robot.sim.render import RenderOptions

_worker_cache: dict = {}  # per process: simulators, predictor, prediction file


def _cached(key, make):
    if key not in _worker_cache:
        _worker_cache[key] = make()
    return _worker_cache[key]


@runtime_checkable
class _Closable(Protocol):
    def close(self) -> None: ...


def close_worker_cache() -> None:
    """Close this process's simulators (their GL contexts) and forget the predictor."""
    for value in _worker_cache.values():
        if isinstance(value, _Closable):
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
    task = _cached(("task", settings.task, "person"), lambda: person_view_task(settings.task))
    if target is not None:
        task.set_target(target)
    return task


def intent_for(task, prediction: Prediction | None) -> str:
    """The episode's task text: what the prediction was made for, else the task's own intent."""
    if prediction is not None and prediction.intent:
        return prediction.intent
    return task.info.intents[0]


def check_source(settings: ExportSettings) -> None:
    """Load the episodes' source once here (a prediction file, a given predictor checkpoint): a
    bad one is refused before the first attempt, not by every attempt in turn."""
    if settings.source == "file":
        from egoman_robot.egoman.readers import read_predictions

        path = settings.predictions
        assert path is not None  # ExportSettings requires it for the file source
        if not _cached(("predictions", path), lambda: read_predictions(path)):
            raise EgomanError(f"{path} holds no predictions")
    elif settings.source == "model" and settings.checkpoint is not None:
        from egoman_robot.predictor.predict import Predictor

        _cached(("predictor", settings.checkpoint), lambda: Predictor.load(settings.checkpoint))


def _predict(settings: ExportSettings, spec: EpisodeSpec) -> Prediction | None:
    if settings.source == "scripted":
        return None  # the episode demonstrates the task itself
    if settings.source == "file":
        from egoman_robot.egoman.readers import read_predictions

        path = settings.predictions
        assert path is not None  # ExportSettings requires it for the file source
        predictions = _cached(("predictions", path), lambda: read_predictions(path))
        return predictions[spec.attempt % len(predictions)]
    import torch

    from egoman_robot.compose.scene_prediction import predict_in_scene
    from egoman_robot.predictor.predict import Predictor

    torch.set_num_threads(1)  # one thread per worker process: many times faster than two here
    predictor = _cached(("predictor", settings.checkpoint), lambda: Predictor.load(settings.checkpoint))
    sampling = SamplingConfig(samples=settings.samples, flow_steps=settings.flow_steps, solver=settings.solver)
    return predict_in_scene(predictor, _person_task(settings, spec.target), spec.seed, sampling=sampling).prediction


def generate_episode(settings: ExportSettings, spec: EpisodeSpec) -> EpisodeResult:
    """Make one episode. Expected failures (unplannable prediction, failed rollout, a successful
    one above the contact force limit) come back as a result with success False and a reason;
    anything else raises."""
    inject(spec.fault)
    task = _robot_task(settings, spec.target)
    stage_s: dict[str, float] = {}
    result = EpisodeResult(spec.attempt, spec.seed, False, "", target=spec.target, stage_s=stage_s)

    t0 = time.perf_counter()
    prediction = _predict(settings, spec)
    stage_s["predict"] = time.perf_counter() - t0
    result.intent = intent_for(task, prediction)

    stride = stride_for(settings.fps, task.control_dt)
    config = EpisodeConfig(mode=settings.mode, samples=settings.samples, selection=settings.selection,
                           rollout=RolloutConfig(cameras=settings.cameras, image_size=settings.image_size,
                                                 image_every=stride, settle_s=settings.settle_s,
                                                 controller=settings.controller,
                                                 target_noise=TargetNoise(settings.target_noise_rad)))
    t0 = time.perf_counter()
    try:
        episode = run_episode(task, spec.seed, config, prediction)
    except EgomanError as exc:
        stage_s["plan"] = time.perf_counter() - t0
        result.reason = f"unplannable: {exc}"
        return result
    run = episode.rollout
    stage_s["plan"] = episode.plan_s
    stage_s["simulate"] = run.wall_s - run.render_s
    stage_s["render"] = run.render_s
    result.intent = intent_for(task, episode.prediction)
    result.sample = episode.planned.sample
    result.progress, result.peak_contact_force_n = run.progress, run.peak_contact_force
    if not run.success:
        result.reason = f"{ROLLOUT_FAILED}: {task.info.success_rule} not met (final {run.progress:.3f})"
        return result
    result.reason = settings.too_forceful(run.peak_contact_force)
    if result.reason:
        return result
    result.success = True
    result.frames = frames_from_rollout(run, stride)
    return result


def kitchen_target(task: str, attempt: int) -> str | None:
    """A multi-object scene acts on its objects in turn; single-object tasks have no target."""
    targets = TASKS[task].info.targets if task in TASKS else ()
    return targets[attempt % len(targets)] if targets else None
