"""What an export is asked for and what each attempt gives back: small data objects shared by
the runner, the workers and the writer (and kept in the dataset's journal). No simulator import."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from egoman_robot.compose.config import EPISODE_MODES, EpisodeMode
from egoman_robot.compose.recording import DEFAULT_MAX_CONTACT_N
from egoman_robot.compose.target_noise import TargetNoise
from egoman_robot.errors import EgomanError
from egoman_robot.export.faults import Fault
from egoman_robot.export.frames import EpisodeFrames
from egoman_robot.export.journal import TOO_FORCEFUL
from egoman_robot.predictor.sampling import SamplingConfig, Solver
from egoman_robot.sim.interface import CAMERAS, CONTROLLERS, DEFAULT_ROBOT_MESHES, Controller, RobotMeshes

Source = Literal["model", "scripted", "file"]
SOURCES: tuple[Source, ...] = ("model", "scripted", "file")
SELECTIONS = ("first", "best")
# Settings added after the first exports, and what a journal without them had: no such check.
LEGACY_SETTINGS = {"max_contact_n": None, "controller": "stiff", "solver": "euler", "target_noise_rad": 0.0}


@dataclass(frozen=True)
class RunConfig:
    episodes: int  # successful episodes the dataset should hold
    workers: int | None = None  # Ray worker processes (default 1, or all of --ray-address's CPUs); 0: in this process
    ray_address: str | None = None  # join this Ray cluster instead of starting a local instance
    episode_timeout_s: float = 600.0
    max_attempts: int | None = None  # default 3 * episodes + 10
    # Seconds between commits (0: after every successful episode). A commit reopens the dataset,
    # which costs more the more files it has: committing every episode of a long run would
    # make thousands of small files and slow every commit down.
    commit_every_s: float = 30.0
    # Test hook (export/faults.py): attempt -> the fault its worker acts out. Empty in production.
    inject_faults: dict[int, Fault] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise EgomanError(f"episodes must be at least 1, not {self.episodes}")
        if self.workers is not None and self.workers < 0:
            raise EgomanError(f"workers must be 0 (in this process) or more, not {self.workers}")
        if self.workers == 0 and self.ray_address:
            raise EgomanError(f"0 workers run in this process: they cannot join the Ray cluster at {self.ray_address}")
        if self.commit_every_s < 0:
            raise EgomanError(f"seconds between commits must be 0 or more, not {self.commit_every_s}")
        if self.episode_timeout_s <= 0:
            raise EgomanError(f"the episode timeout must be positive, not {self.episode_timeout_s} s")


@dataclass(frozen=True)
class ExportSettings:
    """What every episode of one export shares (kept in the dataset; resuming checks it)."""

    task: str
    first_seed: int = 0  # attempt i builds the scene of seed first_seed + i
    source: Source = "model"  # "model": the built-in predictor | "scripted" | "file": official predictions
    predictions: str | None = None  # source "file": an official prediction pickle, record (attempt mod count)
    checkpoint: str | None = None  # source "model": default the shipped checkpoint
    samples: int = SamplingConfig.samples  # K
    flow_steps: int = SamplingConfig.flow_steps
    solver: Solver = SamplingConfig.solver  # the flow's ODE solver (predictor.sampling.Solver)
    mode: EpisodeMode = "snap"  # retargeting (compose.config.EpisodeMode)
    selection: str = "first"  # which sample runs: "first" clean plan, medoid first (fast), or "best" of all K
    fps: int = 20
    cameras: tuple[str, ...] = CAMERAS
    image_size: tuple[int, int] = (128, 128)  # (height, width)
    robot_meshes: RobotMeshes = DEFAULT_ROBOT_MESHES  # how the robot is drawn (sim.interface.RobotMeshes)
    settle_s: float = 1.0
    max_contact_n: float | None = DEFAULT_MAX_CONTACT_N  # N, the largest peak contact force kept; None: no limit
    controller: Controller = "compliant"  # how the robot follows the plan (sim.interface.Controller)
    # std (rad) of the offsets on the executed joint targets on the way to the grasp; the actions
    # stay the plan's (compose.target_noise: data that shows the way back to the path). 0: none
    target_noise_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise EgomanError(f"source must be one of {', '.join(SOURCES)}, not {self.source!r}")
        if self.source == "file" and not self.predictions:
            raise EgomanError("source 'file' needs a predictions file")
        if self.mode not in EPISODE_MODES:
            raise EgomanError(f"mode must be one of {', '.join(EPISODE_MODES)}, not {self.mode!r}")
        if self.selection not in SELECTIONS:
            raise EgomanError(f"sample selection must be one of {', '.join(SELECTIONS)}, not {self.selection!r}")
        SamplingConfig(self.samples, self.flow_steps, self.solver)  # checks all three
        if self.controller not in CONTROLLERS:
            raise EgomanError(f"controller must be one of {', '.join(CONTROLLERS)}, not {self.controller!r}")
        TargetNoise(self.target_noise_rad)  # checks it
        if self.max_contact_n is not None and not self.max_contact_n > 0:
            raise EgomanError(f"the contact force limit must be a positive number of newtons, not {self.max_contact_n}")

    def too_forceful(self, peak_contact_force_n: float) -> str:
        """Why a rollout that pressed this hard is not kept; empty if it is within the limit."""
        if self.max_contact_n is None or peak_contact_force_n <= self.max_contact_n:
            return ""
        return f"{TOO_FORCEFUL}: peak contact {peak_contact_force_n:.1f} N > {self.max_contact_n:g} N"

    def to_json(self) -> dict:
        return {**self.__dict__, "cameras": list(self.cameras), "image_size": list(self.image_size)}

    @classmethod
    def from_json(cls, data: dict) -> ExportSettings:
        """The settings a journal holds; one written before a setting existed had its legacy value."""
        data = {**LEGACY_SETTINGS, **data}
        return cls(**{**data, "cameras": tuple(data["cameras"]), "image_size": tuple(data["image_size"])})


@dataclass(frozen=True)
class EpisodeSpec:
    attempt: int  # position in the export's attempt sequence (the dataset keeps attempt order)
    seed: int  # scene seed; also seeds the predictor's sampling and the planner
    target: str | None = None  # a multi-object scene (the kitchen): the object this attempt acts on
    fault: Fault | None = None  # the test hook of export/faults.py; None in production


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


