"""The predictor in a simulated scene: which task an intent names, the scene as the person sees
it (the ego image without the robot, and the past 0.5 s of the person's wrists: the scripted
demonstration's past motion, which training records also carry), and one prediction from it."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass

from egoman_robot.compose.config import scene_image_name
from egoman_robot.egoman.types import Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.predict import Predictor, PredictorInput, with_hand
from egoman_robot.predictor.sampling import SamplingConfig
from egoman_robot.scripted.human_demo import demo_config_for, demonstrate
from egoman_robot.sim.intents import best_intent_match
from egoman_robot.sim.interface import MultiTarget, SimTask
from egoman_robot.sim.registry import MUJOCO_TASKS, TASKS, TaskClass, make_task
from egoman_robot.sim.render import PERSON_VIEW

EGO = "ego"
IMAGE_SIZE = 224  # px, what the training records are rendered at (compose/training_records.py)


@dataclass(frozen=True)
class ScenePrediction:
    query: PredictorInput  # what the predictor saw
    prediction: Prediction  # its meta holds "predict_s"
    seconds: float  # input rendering and prediction


def task_intent_texts() -> list[str]:
    """Every built-in task's intents as the predictor receives them (naming the hand, for any
    hand choice): the texts of the shipped embedding table (tools/embed_intents.py)."""
    return sorted({with_hand(intent, hand) for task in TASKS.values() for intent in task.info.intents
                   for hand in (None, "left", "right", "both")})


def task_for_intent(intent: str, tasks: Mapping[str, TaskClass]) -> str:
    """The task whose intents share the most content words with `intent` ('open cabinet' ->
    open-cabinet); ties and no overlap are errors that list the tasks."""
    name = best_intent_match(intent, {n: cls.info.intents for n, cls in tasks.items()})
    if name is None:
        known = "; ".join(f"{n}: {cls.info.intents[0]!r}" for n, cls in tasks.items())
        raise EgomanError(f"intent {intent!r} names no single built-in task ({known}); name the task")
    return name


def person_view_task(name: str, **kwargs) -> SimTask:
    """A task whose ego camera renders without the robot, as the training images were made."""
    return make_task(name, render_options=PERSON_VIEW, **kwargs)


def scene_for_intent(intent: str | None, task: str | None = None, person_view: bool = True) -> SimTask:
    """The scene `task` names, else the single-object task `intent` names; in a multi-object
    scene (the kitchen) the intent, if given, picks the target. person_view: its ego camera
    renders without the robot (for the built-in predictor's input)."""
    name = task or task_for_intent(intent or "", {k: v for k, v in MUJOCO_TASKS.items() if not v.info.targets})
    scene = person_view_task(name) if person_view else make_task(name)
    if isinstance(scene, MultiTarget) and intent:
        scene.set_target(task_for_intent(intent, {t: MUJOCO_TASKS[t] for t in scene.info.targets}))
    return scene


def scene_input(task: SimTask, seed: int, intent: str, image_size: int = IMAGE_SIZE) -> PredictorInput:
    """Reset the scene and return what the predictor sees. The task should render its ego camera
    without the robot (person_view_task), as the training images were."""
    task.reset(seed)
    interaction = task.interaction()
    demo = demonstrate(interaction, task.ego_calibration(), intent, samples=1, seed=seed,
                       config=demo_config_for(task.info))
    if demo.past_motion is None:
        raise EgomanError(f"{task.info.name} seed {seed}: no past motion")
    return PredictorInput(task.render(EGO, image_size, image_size), with_hand(intent, interaction.hand),
                          demo.past_motion, image_name=scene_image_name(task.info.name, seed))


def predict_in_scene(predictor: Predictor, task: SimTask, seed: int, intent: str | None = None,
                     sampling: SamplingConfig = SamplingConfig()) -> ScenePrediction:
    """Reset the scene (seed), render what the person sees and predict K trajectories from it
    (the sampling noise seeded by `seed` too). `intent` defaults to the task's first."""
    t0 = time.perf_counter()
    query = scene_input(task, seed, intent or task.info.intents[0])
    prediction = predictor.predict([query], sampling.samples, sampling.flow_steps, seed, solver=sampling.solver)[0]
    seconds = time.perf_counter() - t0
    prediction = dataclasses.replace(prediction, meta={**prediction.meta, "predict_s": seconds})
    return ScenePrediction(query, prediction, seconds)
