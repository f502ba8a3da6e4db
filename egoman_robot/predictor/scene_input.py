"""Predictor inputs from a simulated scene: the ego image as the person sees it (robot hidden)
and the observed past 0.5 s of the person's wrists (the scripted demonstration's past motion,
which training records also carry); and which built-in task an intent text asks for."""

from __future__ import annotations

import re

from egoman_robot.errors import EgomanError
from egoman_robot.predictor.predict import PredictorInput, with_hand
from egoman_robot.scripted.human_demo import demo_config_for, demonstrate
from egoman_robot.sim.interface import SimTask
from egoman_robot.sim.registry import make_task
from egoman_robot.sim.render import PERSON_VIEW

EGO = "ego"
IMAGE_SIZE = 224  # what the training records are rendered at (sim_eval/make_training_records.py)
_STOP = {"the", "a", "an", "with", "hand", "hands", "left", "right", "both", "up", "door", "to", "of"}


def _words(text: str) -> set[str]:
    return set(re.findall(r"[a-z]+", text.lower())) - _STOP


def task_for_intent(intent: str, tasks: dict[str, type]) -> str:
    """The task whose intents share the most content words with `intent` ('open cabinet' ->
    open-cabinet); ties and no overlap are errors that list the tasks."""
    words = _words(intent)
    scores = {name: max(len(words & _words(i)) for i in cls.info.intents) for name, cls in tasks.items()}
    best = max(scores.values(), default=0)
    winners = [name for name, s in scores.items() if s == best]
    if best == 0 or len(winners) > 1:
        known = "; ".join(f"{n}: {cls.info.intents[0]!r}" for n, cls in tasks.items())
        raise EgomanError(f"intent {intent!r} names no single built-in task ({known}); give --task")
    return winners[0]


def person_view_task(name: str, **kwargs) -> SimTask:
    """A task whose ego camera renders without the robot, as the training images were made."""
    return make_task(name, render_options=PERSON_VIEW, **kwargs)


def scene_input(task: SimTask, seed: int, intent: str, image_size: int = IMAGE_SIZE) -> PredictorInput:
    """Reset the scene and return what the predictor sees. The task should render its ego camera
    without the robot (person_view_task), as the training images were."""
    task.reset(seed)
    interaction = task.interaction()
    demo = demonstrate(interaction, task.ego_calibration(), intent, samples=1, seed=seed, config=demo_config_for(task))
    if demo.past_motion is None:
        raise EgomanError(f"{task.info.name} seed {seed}: no past motion")
    return PredictorInput(task.render(EGO, image_size, image_size), with_hand(intent, interaction.hand),
                          demo.past_motion, image_name=f"{task.info.name}_{seed}.png")
