"""Scripted human demonstrations: human-like wrist trajectories for a known Interaction,
written as EgoMAN predictions (raw Aria camera frame at t0, 10 Hz, both wrists, K samples).

The acting wrist starts its reach 0.4 s before t0 (so the past motion shows it), moves with a
bell-shaped (minimum-jerk-like) speed profile to a pre-grasp point behind the grasp, runs
the last centimetres straight along approach_dir and arrives at CONTACT in the pose that the
HandToTool mapping turns into the grasp pose. It then follows the object's articulation
(arc about a hinge, line, lift, push) with a minimum-jerk profile until its END. The other
wrist rests near the body. Everything is built in the robot base frame for the tool centre
point (TCP) and then expressed in the camera frame through the calibration.

Window: the K samples' timings differ (DemoConfig.timing_jitter), so the trajectory runs to
the slowest sample's END (at most LAST_TRUSTED_STEP); a sample that ends earlier holds its
final pose, both hands, still from its own END to the window's end. The shared waypoints are
the nominal demonstration's (its END may lie before the window's last step); meta holds each
sample's own CONTACT and END. `cut_at_end` gives EgoMAN's own layout (END is the last step),
which `scripted_prediction` (the CLI's stand-in for a prediction) returns.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TypeVar

import numpy as np
from scipy.ndimage import gaussian_filter1d

from egoman_robot.egoman.format import FPS, LAST_TRUSTED_STEP, PAST_FRAMES
from egoman_robot.egoman.intent_text import acting_hands_from_text, with_hands
from egoman_robot.egoman.types import HANDS, PastMotion, Prediction, Waypoint, WristTrajectory
from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS, HandToTool
from egoman_robot.scripted.profiles import MINIMUM_JERK, bell
from egoman_robot.scripted.wrist_pose import (
    axis_rotations,
    relaxed_rotation,
    rotvecs_to_matrices,
    slerp,
    turn_towards,
    wrist_rotation_for_tool,
)
from egoman_robot.sim.interface import Interaction, TaskInfo

_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class DemoConfig:
    """Nominal timing, geometry and variability (robot base frame; metres, seconds, degrees)."""

    # Nominal durations grow linearly with the reach distance / the TCP's manipulation path over
    # these ranges (Fitts-like) and are rounded to the 10 Hz grid, so the nominal CONTACT and END
    # fall exactly on steps. The longest total, 1.4 + 1.6 s, stays far below the 4.3 s limit.
    approach_s: tuple[float, float] = (1.0, 1.4)  # t0 -> CONTACT
    approach_dist_m: tuple[float, float] = (0.2, 0.6)
    manipulation_s: tuple[float, float] = (1.0, 1.6)  # CONTACT -> END
    manipulation_path_m: tuple[float, float] = (0.05, 0.35)
    lead_s: float = 0.4  # the reach starts this long before t0: the past motion shows it starting
    approach_shape: tuple[float, float] = (2.0, 2.6)  # speed ∝ τ²(1-τ)^2.6: peak at 43 %, long deceleration
    manipulation_shape: tuple[float, float] = MINIMUM_JERK

    # Geometry. Poses are for the right hand; the left hand mirrors y.
    pregrasp_m: float = 0.06  # the last 6 cm of the reach run straight along approach_dir
    start_pos: tuple[float, float, float] = (0.20, -0.25, 0.20)  # acting wrist before the reach
    rest_pos: tuple[float, float, float] = (0.15, -0.28, 0.12)  # the other, idle wrist
    # Two-hand reaches start in front of each own shoulder/arm (a bimanual robot's arms stand at
    # y = -/+0.35 m): the one-hand start, 0.25 m right of the midline, is 0.1 m from the right
    # arm's base there and sends its IK into a folded branch.
    bimanual_start_pos: tuple[float, float, float] = (0.40, -0.35, 0.15)
    palm_tilt_deg: float = 30.0  # relaxed palm: down, turned this much towards the midline
    max_start_turn_deg: float = 50.0  # the reach starts at most this far from the grasp orientation

    # Variability across the K samples (sample 0 is the nominal, plus noise, if nominal_first).
    timing_jitter: float = 0.15  # approach and manipulation durations × U(1 ± 0.15), independently
    shape_jitter: float = 0.25  # profile exponents × U(1/1.25, 1.25): peak speed about ±10 %
    grasp_jitter_m: float = 0.01  # grasp point: uniform in a ball of this radius
    start_jitter_m: float = 0.03
    start_turn_deg: float = 8.0
    rest_jitter_m: float = 0.02
    rest_drift_m: float = 0.02  # the idle wrist drifts this far over the window
    noise_pos_m: float = 0.0015  # smooth noise, std per axis (about 2.6 mm in norm)
    noise_rot_deg: float = 1.0  # smooth noise, std per axis (about 1.6 deg in norm)
    noise_smooth_steps: float = 1.5  # Gaussian smoothing of the noise, in 10 Hz steps
    nominal_first: bool = True

    def __post_init__(self) -> None:
        if self.approach_s[1] + self.manipulation_s[1] > LAST_TRUSTED_STEP / FPS:
            raise ValueError(f"approach + manipulation may reach {self.approach_s[1] + self.manipulation_s[1]} s: "
                             f"above EgoMAN's {LAST_TRUSTED_STEP / FPS} s horizon")
        if min(self.approach_s[0], self.manipulation_s[0]) < 2 / FPS or self.lead_s < 0:
            raise ValueError("durations must be at least two steps and lead_s >= 0")


@dataclass(frozen=True)
class _Variation:
    """One sample's deviation from the nominal demonstration."""

    approach_scale: float = 1.0
    manipulation_scale: float = 1.0
    shape_scale: float = 1.0
    grasp_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start_turn: np.ndarray = field(default_factory=lambda: np.eye(3))
    rest_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rest_turn: np.ndarray = field(default_factory=lambda: np.eye(3))
    rest_drift: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class _Scene:
    """What every sample shares: the interaction, the contact pose and the nominal timing."""

    ix: Interaction
    other: str  # the idle hand
    tcp_offset: np.ndarray  # (3,) TCP in wrist coordinates
    R_contact: np.ndarray  # R_base_wrist at CONTACT (inverse HandToTool)
    R_start: np.ndarray  # relaxed orientation before the reach, turned towards R_contact
    start_wrist: np.ndarray  # (3,)
    approach_steps: int  # nominal t0 -> CONTACT
    manipulation_steps: int  # nominal CONTACT -> END


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _side(p: tuple[float, float, float], hand: str) -> np.ndarray:
    return np.array([p[0], p[1] if hand == "right" else -p[1], p[2]])


def _ball(rng: np.random.Generator, radius: float) -> np.ndarray:
    """Uniform in a ball (always draws 4 numbers, for reproducible streams)."""
    v, u = rng.normal(size=3), rng.uniform()
    return radius * u ** (1 / 3) * v / np.linalg.norm(v)


def _steps(seconds: float) -> int:
    return int(np.floor(seconds * FPS + 0.5))


def _motion_direction(ix: Interaction) -> np.ndarray:
    if ix.motion == "line":
        if ix.direction is None:
            raise EgomanError("a 'line' interaction needs a direction")
        return _unit(ix.direction)
    if ix.motion == "lift":
        return _UP if ix.direction is None else _unit(ix.direction)
    if ix.motion == "push":
        return _unit(ix.approach_dir)
    raise EgomanError(f"unknown interaction motion {ix.motion!r} (arc, line, lift, push)")


def _hinge(ix: Interaction) -> tuple[np.ndarray, np.ndarray]:
    """An 'arc' interaction's hinge_pos and hinge_axis (_scene has checked that both are given)."""
    if ix.hinge_pos is None or ix.hinge_axis is None:
        raise EgomanError("an 'arc' interaction needs hinge_pos and hinge_axis")
    return ix.hinge_pos, ix.hinge_axis


def _manipulation_path_m(ix: Interaction) -> float:
    """How far the TCP travels during the manipulation."""
    if ix.motion != "arc":
        return abs(ix.amount)
    hinge_pos, hinge_axis = _hinge(ix)
    radial = np.asarray(ix.grasp_pos, dtype=float) - np.asarray(hinge_pos, dtype=float)
    radial = radial - (radial @ _unit(hinge_axis)) * _unit(hinge_axis)
    return abs(ix.amount) * float(np.linalg.norm(radial))


def _scene(ix: Interaction, hand_to_tool: HandToTool, config: DemoConfig) -> _Scene:
    if ix.hand not in HANDS:
        raise EgomanError(f"interaction hand must be 'left' or 'right', not {ix.hand!r}")
    if ix.motion == "arc" and (ix.hinge_pos is None or ix.hinge_axis is None):
        raise EgomanError("an 'arc' interaction needs hinge_pos and hinge_axis")
    if ix.motion != "arc":
        _motion_direction(ix)  # validates the motion early
    a, c = _unit(ix.approach_dir), np.asarray(ix.closing_dir, dtype=float)
    if np.linalg.norm(c - (c @ a) * a) < 1e-6:
        raise EgomanError("closing_dir must not be parallel to approach_dir")
    tcp = np.asarray(hand_to_tool.tcp_offset_wrist, dtype=float)
    R_contact = wrist_rotation_for_tool(ix.approach_dir, ix.closing_dir, hand_to_tool)
    R_start = turn_towards(R_contact, relaxed_rotation(ix.hand, config.palm_tilt_deg), config.max_start_turn_deg)
    start_wrist = _side(config.start_pos, ix.hand)
    pregrasp = np.asarray(ix.grasp_pos, dtype=float) - config.pregrasp_m * _unit(ix.approach_dir)
    reach_m = float(np.linalg.norm(pregrasp - (start_wrist + R_start @ tcp))) + config.pregrasp_m
    approach_s = np.interp(reach_m, config.approach_dist_m, config.approach_s)
    manipulation_s = np.interp(_manipulation_path_m(ix), config.manipulation_path_m, config.manipulation_s)
    other = HANDS[1 - HANDS.index(ix.hand)]
    return _Scene(ix, other, tcp, R_contact, R_start, start_wrist, _steps(approach_s), _steps(manipulation_s))


def _draw_variation(rng: np.random.Generator, config: DemoConfig) -> _Variation:
    j, turn = config.timing_jitter, np.radians(config.start_turn_deg)
    return _Variation(
        approach_scale=rng.uniform(1 - j, 1 + j),
        manipulation_scale=rng.uniform(1 - j, 1 + j),
        shape_scale=np.exp(rng.uniform(-1, 1) * np.log1p(config.shape_jitter)),
        grasp_offset=_ball(rng, config.grasp_jitter_m),
        start_offset=_ball(rng, config.start_jitter_m),
        start_turn=rotvecs_to_matrices(_ball(rng, turn)),
        rest_offset=_ball(rng, config.rest_jitter_m),
        rest_turn=rotvecs_to_matrices(_ball(rng, turn / 2)),
        rest_drift=_ball(rng, config.rest_drift_m),
    )


def _reach_path(start: np.ndarray, pregrasp: np.ndarray, grasp: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(N, 3) TCP positions for path progress s: a cubic Hermite curve from `start` to the
    pre-grasp point whose end tangent is the approach direction, then a straight line to the
    grasp; s is split in proportion to the lengths, so the speed is continuous at the joint."""
    transport, final = float(np.linalg.norm(pregrasp - start)), float(np.linalg.norm(grasp - pregrasp))
    s_pre = transport / max(transport + final, 1e-12)
    line = s >= s_pre
    out = np.empty((len(s), 3))
    w = (s[line] - s_pre) / max(1.0 - s_pre, 1e-12)
    out[line] = pregrasp + np.outer(w, grasp - pregrasp)
    u = (s[~line] / max(s_pre, 1e-12))[:, None]
    end_tangent = transport * (grasp - pregrasp) / max(final, 1e-12) if final > 0 else pregrasp - start
    out[~line] = ((2 * u**3 - 3 * u**2 + 1) * start + (u**3 - 2 * u**2 + u) * (pregrasp - start)
                  + (-2 * u**3 + 3 * u**2) * pregrasp + (u**3 - u**2) * end_tangent)
    return out


def _manipulate(ix: Interaction, grasp: np.ndarray, R_contact: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP positions and wrist rotations at manipulation progress m (0 at CONTACT, 1 at its end)."""
    if ix.motion == "arc":  # the grasp pose turns rigidly about the hinge: the palm stays on the handle
        hinge_pos, hinge_axis = _hinge(ix)
        turns = axis_rotations(hinge_axis, m * ix.amount)
        hinge = np.asarray(hinge_pos, dtype=float)
        return hinge + turns @ (grasp - hinge), turns @ R_contact
    return grasp + np.outer(m * ix.amount, _motion_direction(ix)), np.repeat(R_contact[None], len(m), axis=0)


def _acting(scene: _Scene, var: _Variation, times: np.ndarray, config: DemoConfig) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Noise-free TCP positions (N, 3), wrist rotations (N, 3, 3), contact and end times (s)."""
    ix = scene.ix
    approach_dir = _unit(ix.approach_dir)
    grasp = np.asarray(ix.grasp_pos, dtype=float) + var.grasp_offset
    R_start = var.start_turn @ scene.R_start
    start_tcp = scene.start_wrist + var.start_offset + R_start @ scene.tcp_offset
    t_contact = scene.approach_steps / FPS * var.approach_scale
    t_onset = -config.lead_s * var.approach_scale
    t_end = t_contact + scene.manipulation_steps / FPS * var.manipulation_scale

    s = bell(times - t_onset, t_contact - t_onset, tuple(var.shape_scale * np.array(config.approach_shape)))
    tcp = _reach_path(start_tcp, grasp - config.pregrasp_m * approach_dir, grasp, s)
    rot = slerp(R_start, scene.R_contact, s)  # the hand turns on the same profile as it moves
    after = times >= t_contact
    m = bell(times[after] - t_contact, t_end - t_contact, tuple(var.shape_scale * np.array(config.manipulation_shape)))
    tcp[after], rot[after] = _manipulate(ix, grasp, scene.R_contact, m)
    return tcp, rot, t_contact, t_end


def _idle(scene: _Scene, var: _Variation, times: np.ndarray, config: DemoConfig,
          t_stop: float) -> tuple[np.ndarray, np.ndarray]:
    """The other wrist: a rest pose with a slow drift, finished at t_stop (the sample's END)."""
    rest = _side(config.rest_pos, scene.other) + var.rest_offset
    pos = rest + np.outer(bell(times - times[0], max(t_stop - times[0], 1e-9)), var.rest_drift)
    rot = var.rest_turn @ relaxed_rotation(scene.other, config.palm_tilt_deg)
    return pos, np.repeat(rot[None], len(times), axis=0)


def _smooth_noise(rng: np.random.Generator, n: int, std: float, smooth_steps: float) -> np.ndarray:
    """(n, 3) Gaussian noise, low-passed like hand tremor/tracking error, with per-axis `std`."""
    pad = int(np.ceil(4 * smooth_steps))  # filter a longer stretch: no inflated variance at the ends
    white = rng.normal(size=(n + 2 * pad, 3))
    if smooth_steps <= 0:
        return std * white
    impulse = np.zeros(2 * pad + 1)
    impulse[pad] = 1.0
    gain = np.linalg.norm(gaussian_filter1d(impulse, smooth_steps, mode="constant"))
    return std * gaussian_filter1d(white, smooth_steps, axis=0)[pad:pad + n] / gain


def _end_step(t_end: float) -> int:
    """A sample's END step: its end time on the 10 Hz grid (meta's sample_end_step)."""
    return int(np.floor(t_end * FPS + 0.5))


def _hold_after_end(pos: np.ndarray, rot: np.ndarray, t_end: float) -> None:
    """Freeze both wrists (in place) from the sample's END step to the window's end."""
    stop = PAST_FRAMES + _end_step(t_end)
    if stop < len(pos) - 1:
        pos[stop + 1:], rot[stop + 1:] = pos[stop], rot[stop]


def _sample(scene: _Scene, var: _Variation, times: np.ndarray, config: DemoConfig,
            rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Both wrists (N, 2, 3) and (N, 2, 3, 3) in the base frame, still after the sample's END;
    noise-free if rng is None."""
    tcp, rot_act, t_contact, t_end = _acting(scene, var, times, config)
    pos_idle, rot_idle = _idle(scene, var, times, config, _end_step(t_end) / FPS)
    if rng is not None:
        n, smooth, rot_std = len(times), config.noise_smooth_steps, np.radians(config.noise_rot_deg)
        tcp = tcp + _smooth_noise(rng, n, config.noise_pos_m, smooth)
        rot_act = rotvecs_to_matrices(_smooth_noise(rng, n, rot_std, smooth)) @ rot_act
        pos_idle = pos_idle + _smooth_noise(rng, n, config.noise_pos_m, smooth)
        rot_idle = rotvecs_to_matrices(_smooth_noise(rng, n, rot_std, smooth)) @ rot_idle
    h = HANDS.index(scene.ix.hand)
    pos, rot = np.empty((len(times), 2, 3)), np.empty((len(times), 2, 3, 3))
    pos[:, h], rot[:, h] = tcp - rot_act @ scene.tcp_offset, rot_act  # wrist = TCP - R_wrist @ offset
    pos[:, 1 - h], rot[:, 1 - h] = pos_idle, rot_idle
    _hold_after_end(pos, rot, t_end)
    return pos, rot, t_contact, t_end


def _intent_text(intent: str, hands: tuple[str, ...]) -> str:
    """The intent, naming the acting hands like EgoMAN's training questions (" with right hand").

    An intent that names the acting hands, or more, is kept as it is (e.g. a "both hands" intent
    for a two-arm lift whose Interaction describes one hand's job); one that names a hand
    that does not act is a contradiction.
    """
    named = acting_hands_from_text(intent)
    if named is not None and not set(hands) <= set(named):
        if len(hands) == 1:
            raise EgomanError(f"intent {intent!r} names the {named[0]} hand, but the interaction is for the "
                              f"{hands[0]} hand")
        raise EgomanError(f"intent {intent!r} names only the {named[0]} hand, but both hands act")
    return with_hands(intent, hands)


V = TypeVar("V")  # one sample's variation: a _Variation, or one per hand
SampleFn = Callable[[V, np.ndarray, "np.random.Generator | None"], tuple[np.ndarray, np.ndarray, float, float]]


def _to_prediction(sample: SampleFn[V], draw: Callable[[np.random.Generator], V], nominal: V,
                   approach_steps: int, end_step: int, calibration: Calibration, intent: str,
                   acting_hands: tuple[str, ...], samples: int, seed: int, meta: dict) -> Prediction:
    """K samples of `sample(variation, times, rng)` (base-frame wrists (N, 2, 3), (N, 2, 3, 3)
    at `times`, contact and end times) as a Prediction in the raw camera frame. The window
    runs to the slowest sample's END (capped at LAST_TRUSTED_STEP); the waypoints are the
    nominal sample's, at steps approach_steps and end_step."""
    T_cam_base = np.linalg.inv(calibration.T_base_cam_raw)
    R_cb, p_cb = T_cam_base[:3, :3], T_cam_base[:3, 3]

    def to_cam(pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return pos @ R_cb.T + p_cb, np.einsum("ij,...jk->...ik", R_cb, rot)

    config: DemoConfig = meta["config"]
    rng = np.random.default_rng(seed)
    # Every sample's variation first (drawn for sample 0 too: later samples do not depend on
    # nominal_first), so that the window can run to the slowest one's END; then their noise.
    variations = [draw(rng) for _ in range(samples)]
    if config.nominal_first:
        variations[0] = nominal
    nominal_times = _times(end_step)
    timing = np.array([sample(var, nominal_times[:1], None)[2:] for var in variations])  # (K, 2): contact, end s
    contact_s, end_s = timing[:, 0], timing[:, 1]
    window = min(max(end_step, max(_end_step(t) for t in end_s)), LAST_TRUSTED_STEP)
    times = _times(window)
    pos = np.empty((samples, len(times), 2, 3))
    rot = np.empty((samples, len(times), 2, 3, 3))
    for k, var in enumerate(variations):
        pos[k], rot[k] = to_cam(*sample(var, times, rng)[:2])

    nominal_pos, nominal_rot = to_cam(*sample(nominal, times, None)[:2])
    steps = {"start": 0, "contact": approach_steps, "end": end_step}
    waypoints = {stage: Waypoint(stage, step / FPS, step, nominal_pos[PAST_FRAMES + step], nominal_rot[PAST_FRAMES + step])
                 for stage, step in steps.items()}
    past_times = times[:PAST_FRAMES]
    sample_past = tuple(PastMotion(past_times, pos[k, :PAST_FRAMES], rot[k, :PAST_FRAMES]) for k in range(samples))
    return Prediction(
        intent=intent,
        acting_hands=acting_hands,
        trajectory=WristTrajectory(times[PAST_FRAMES:], pos[:, PAST_FRAMES:], rot[:, PAST_FRAMES:]),
        waypoints=waypoints,
        action_embedding=None,
        past_motion=sample_past[0],
        source=f"scripted:{intent}#seed{seed}",
        meta={"scripted": True, "calibration": calibration.name, "seed": seed, **meta,
              "sample_contact_s": contact_s, "sample_end_s": end_s,
              "sample_contact_step": np.floor(contact_s * FPS + 0.5).astype(int),
              "sample_end_step": np.array([_end_step(t) for t in end_s], dtype=int),
              "sample_past_motion": sample_past},
    )


def _times(last_step: int) -> np.ndarray:
    return np.arange(-PAST_FRAMES, last_step + 1) / FPS  # past frames, then steps 0 .. the window's last


def demo_config_for(info: TaskInfo) -> DemoConfig:
    """The demonstration settings a task's hints ask for (e.g. the kitchen's: the person waits at
    rest until t0), the defaults where it gives none."""
    hints, config = info.demonstration, DemoConfig()
    changes: dict = {}
    if hints.lead_s is not None:
        changes["lead_s"] = hints.lead_s
    if hints.max_start_turn_deg is not None:
        changes["max_start_turn_deg"] = hints.max_start_turn_deg
    if hints.start_at_rest:
        changes["start_pos"] = config.rest_pos
    return replace(config, **changes)


def cut_at_end(pred: Prediction) -> Prediction:
    """The prediction in EgoMAN's own layout, its trajectory cut at the END waypoint (the last
    step there; egoman.readers.write_predictions requires it). Samples slower than the nominal
    are then cut mid-manipulation; meta keeps their own steps."""
    n = pred.end_step + 1
    traj = pred.trajectory
    return replace(pred, trajectory=WristTrajectory(traj.times_s[:n], traj.pos_cam[:, :n], traj.rot_cam[:, :n]))


def demonstrate(interaction: Interaction, calibration: Calibration, intent: str, samples: int = 10, seed: int = 0,
                hand_to_tool: HandToTool = HAND_TO_TOOL_PRESETS["palm"], config: DemoConfig = DemoConfig()) -> Prediction:
    """K human-like demonstrations of `interaction`, as an EgoMAN prediction in the raw camera frame.

    Deterministic given the seed. The waypoints are the nominal, noise-free trajectory's poses
    at START (step 0), CONTACT (end of the approach) and END (end of the manipulation), shared
    by all samples. The trajectory runs to the slowest sample's END (at most LAST_TRUSTED_STEP,
    so it may be longer than the nominal END); a sample that ends earlier holds still after
    its own END. meta holds each sample's own contact/end times and steps (an END beyond
    LAST_TRUSTED_STEP is cut there, like real predictions) and each sample's own past motion.
    """
    if samples < 1:
        raise EgomanError(f"samples must be >= 1, got {samples}")
    scene = _scene(interaction, hand_to_tool, config)
    intent = _intent_text(intent, (interaction.hand,))
    end_step = scene.approach_steps + scene.manipulation_steps
    return _to_prediction(
        lambda var, times, rng: _sample(scene, var, times, config, rng), lambda rng: _draw_variation(rng, config),
        _Variation(), scene.approach_steps, end_step, calibration, intent, (interaction.hand,), samples, seed,
        {"interaction": interaction, "hand_to_tool": hand_to_tool, "config": config})


def _bimanual_scenes(interactions: dict[str, Interaction], hand_to_tool: HandToTool,
                     config: DemoConfig) -> dict[str, _Scene]:
    """Each hand's scene, reaching from in front of its own arm, on one nominal timeline: the
    slower hand's approach and manipulation set both (a two-handed lift moves together)."""
    if set(interactions) != set(HANDS) or any(ix.hand != hand for hand, ix in interactions.items()):
        raise EgomanError(f"a two-hand demonstration needs one Interaction per hand, keyed by its hand; "
                          f"got {sorted(interactions)}")
    start_config = replace(config, start_pos=config.bimanual_start_pos)
    scenes = {hand: _scene(interactions[hand], hand_to_tool, start_config) for hand in HANDS}
    approach = max(sc.approach_steps for sc in scenes.values())
    manipulation = max(sc.manipulation_steps for sc in scenes.values())
    return {hand: replace(sc, approach_steps=approach, manipulation_steps=manipulation) for hand, sc in scenes.items()}


def _draw_bimanual_variation(rng: np.random.Generator, config: DemoConfig) -> dict[str, _Variation]:
    """Per hand its own geometry; the timing (durations, profile shape) is the first hand's for
    both, so the two hands reach CONTACT and END together in every sample."""
    first, second = (_draw_variation(rng, config) for _ in HANDS)
    return {HANDS[0]: first, HANDS[1]: replace(second, approach_scale=first.approach_scale,
                                               manipulation_scale=first.manipulation_scale,
                                               shape_scale=first.shape_scale)}


def _bimanual_sample(scenes: dict[str, _Scene], var: dict[str, _Variation], times: np.ndarray, config: DemoConfig,
                     rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Both wrists acting, (N, 2, 3) and (N, 2, 3, 3) in the base frame, still after the
    sample's END; noise-free if rng is None."""
    pos, rot = np.empty((len(times), 2, 3)), np.empty((len(times), 2, 3, 3))
    for h, hand in enumerate(HANDS):
        scene = scenes[hand]
        tcp, rot_h, t_contact, t_end = _acting(scene, var[hand], times, config)
        if rng is not None:
            smooth = config.noise_smooth_steps
            tcp = tcp + _smooth_noise(rng, len(times), config.noise_pos_m, smooth)
            rot_h = rotvecs_to_matrices(_smooth_noise(rng, len(times), np.radians(config.noise_rot_deg), smooth)) @ rot_h
        pos[:, h], rot[:, h] = tcp - rot_h @ scene.tcp_offset, rot_h  # wrist = TCP - R_wrist @ offset
    _hold_after_end(pos, rot, t_end)
    return pos, rot, t_contact, t_end  # the same times for both hands (shared timing)


def demonstrate_bimanual(interactions: dict[str, Interaction], calibration: Calibration, intent: str,
                         samples: int = 10, seed: int = 0, hand_to_tool: HandToTool = HAND_TO_TOOL_PRESETS["palm"],
                         config: DemoConfig = DemoConfig()) -> Prediction:
    """K two-handed demonstrations (acting_hands ("left", "right")): each hand does its own
    Interaction, both on one timeline with the same CONTACT and END (nominal and per sample),
    each reach starting at config.bimanual_start_pos (mirrored for the left hand). Otherwise
    like `demonstrate`; meta["interactions"] holds both Interactions."""
    if samples < 1:
        raise EgomanError(f"samples must be >= 1, got {samples}")
    scenes = _bimanual_scenes(interactions, hand_to_tool, config)
    approach_steps = scenes[HANDS[0]].approach_steps
    end_step = approach_steps + scenes[HANDS[0]].manipulation_steps
    return _to_prediction(
        lambda var, times, rng: _bimanual_sample(scenes, var, times, config, rng),
        lambda rng: _draw_bimanual_variation(rng, config), {hand: _Variation() for hand in HANDS},
        approach_steps, end_step, calibration, _intent_text(intent, HANDS), HANDS, samples, seed,
        {"interactions": dict(interactions), "hand_to_tool": hand_to_tool, "config": config})


# Built-in scenes for intents without a simulated task (the CLI's --intent). Base frame.
SCRIPTED_INTERACTIONS = {
    # A cabinet door hinged on its left (+y), 25 cm wide, with a vertical bar handle; the
    # gripper approaches along +x and closes across the bar (along y); the door opens 40 deg
    # towards the robot (-40 deg about +z). The grasp is at the height where the first version
    # put the tool (its wrist was at z = 0.35 and the tool 8 cm above): lower, a Panda holding
    # its tool horizontal 0.65 m out runs joint 5 into its limit.
    "open cabinet": Interaction(
        hand="right", grasp_pos=np.array([0.65, -0.05, 0.43]), approach_dir=np.array([1.0, 0.0, 0.0]),
        closing_dir=np.array([0.0, 1.0, 0.0]), motion="arc", amount=float(np.radians(-40.0)),
        hinge_pos=np.array([0.65, 0.20, 0.43]), hinge_axis=np.array([0.0, 0.0, 1.0])),
}


def scripted_prediction(intent: str, calibration: Calibration, samples: int = 10, seed: int = 0) -> Prediction:
    """A K-sample demonstration of a built-in scene whose key words all appear in `intent`
    (e.g. "open the cabinet with left hand"); the intent's hand, if it names one, acts.

    It stands in for an EgoMAN prediction (the CLI plans it, and may write it), so it comes in
    EgoMAN's own layout: cut at the nominal END, the last step (`cut_at_end`); the planner opens
    the gripper there and releases on the last step. `demonstrate` gives the whole window."""
    words = set(re.findall(r"[a-z]+", intent.lower()))
    key = next((k for k in SCRIPTED_INTERACTIONS if set(k.split()) <= words), None)
    if key is None:
        raise EgomanError(f"no built-in demonstration for intent {intent!r} (known: {', '.join(SCRIPTED_INTERACTIONS)})")
    interaction = SCRIPTED_INTERACTIONS[key]
    named = acting_hands_from_text(intent)
    if named is not None and len(named) == 1:
        interaction = replace(interaction, hand=named[0])
    elif named is not None:
        raise EgomanError(f"the built-in demonstration of {key!r} is one-handed; intent {intent!r} names both hands")
    return cut_at_end(demonstrate(interaction, calibration, intent, samples=samples, seed=seed))
