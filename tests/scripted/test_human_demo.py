"""The scripted human demonstrator: geometry through retargeting, timing, speeds, format."""

from dataclasses import replace

import numpy as np
import pytest

from egoman_robot.egoman.format import LAST_TRUSTED_STEP
from egoman_robot.egoman.readers import read_predictions, write_predictions
from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.retarget.retarget import retarget
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS, axis_vector
from egoman_robot.scripted.human_demo import (
    SCRIPTED_INTERACTIONS,
    DemoConfig,
    cut_at_end,
    demonstrate,
    demonstrate_bimanual,
    scripted_prediction,
)
from egoman_robot.scripted.profiles import MINIMUM_JERK, bell, peak_rate
from egoman_robot.sim.interface import Interaction

CABINET = SCRIPTED_INTERACTIONS["open cabinet"]
QUIET = DemoConfig(noise_pos_m=0.0, noise_rot_deg=0.0)  # sample 0 is then exactly the nominal
X, Y, Z = np.eye(3)

# A drawer pulled 20 cm, a box lifted 15 cm from above, a laptop lid pressed 4 cm, and a lid
# closed by pushing it about its hinge without a grasp (left hand).
DRAWER = Interaction("right", np.array([0.55, -0.10, 0.30]), X, Y, "line", 0.20, direction=-X)
LIFT = Interaction("right", np.array([0.50, -0.10, 0.15]), -Z, Y, "lift", 0.15)
PUSH = Interaction("right", np.array([0.50, 0.00, 0.20]), -Z, Y, "push", 0.04, grip=False)
LID = Interaction("left", np.array([0.50, 0.05, 0.30]), -Z, Y, "arc", np.radians(-60.0),
                  hinge_pos=np.array([0.70, 0.05, 0.12]), hinge_axis=Y, grip=False)


@pytest.fixture(scope="module")
def calib():
    return load_calibration()


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _tool(pred, k, robot, calib):
    """The acting arm's retargeted tool trajectory of sample k."""
    return retarget(pred, k, robot, calib).arms[0]


def _angle_deg(u, v):
    return np.degrees(np.arccos(np.clip(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v), -1.0, 1.0)))


def _completed(pred):
    """Samples whose manipulation ends within the window (all, unless one outlasts LAST_TRUSTED_STEP)."""
    return [k for k, s in enumerate(pred.meta["sample_end_step"]) if s <= pred.trajectory.num_steps - 1]


def _with_preset(robot, preset):
    return replace(robot, arms=(replace(robot.arms[0], hand_to_tool=HAND_TO_TOOL_PRESETS[preset]),))


# ---------------------------------------------------------------- geometry through retargeting


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_sample_reaches_the_grasp_along_the_approach_direction(calib, panda, seed):
    pred = scripted_prediction("open cabinet", calib, samples=10, seed=seed)
    approach_tool = axis_vector(panda.arms[0].tool_approach_axis)
    for k, c in enumerate(pred.meta["sample_contact_step"]):
        tool = _tool(pred, k, panda, calib)
        assert np.linalg.norm(tool.pos_base[c] - CABINET.grasp_pos) < 0.015, k
        assert _angle_deg(tool.rot_base[c] @ approach_tool, CABINET.approach_dir) < 5.0, k


@pytest.mark.parametrize("preset", sorted(HAND_TO_TOOL_PRESETS))
@pytest.mark.parametrize("ix", [CABINET, DRAWER, LIFT, PUSH, LID], ids=["arc", "line", "lift", "push", "lid"])
def test_the_nominal_contact_is_the_exact_inverse_of_the_hand_to_tool_mapping(calib, panda, preset, ix):
    robot = _with_preset(panda, preset)
    pred = demonstrate(ix, calib, "do it", samples=2, seed=3, hand_to_tool=HAND_TO_TOOL_PRESETS[preset], config=QUIET)
    tool = _tool(pred, 0, robot, calib)
    c, arm = pred.contact_step, robot.arms[0]
    np.testing.assert_allclose(tool.pos_base[c], ix.grasp_pos, atol=1e-6)
    np.testing.assert_allclose(tool.rot_base[c] @ axis_vector(arm.tool_approach_axis), ix.approach_dir, atol=1e-6)
    np.testing.assert_allclose(tool.rot_base[c] @ axis_vector(arm.tool_closing_axis), ix.closing_dir, atol=1e-6)


def test_the_last_centimetres_run_straight_along_the_approach_direction(calib, panda):
    pred = demonstrate(CABINET, calib, "open cabinet", config=QUIET)
    tcp = _tool(pred, 0, panda, calib).pos_base[: pred.contact_step + 1] - CABINET.grasp_pos
    along = tcp @ CABINET.approach_dir
    final = np.linalg.norm(tcp, axis=1) < QUIET.pregrasp_m - 1e-9
    assert final.sum() >= 2  # some steps lie on the final stretch
    assert np.all(along[final] <= 1e-9)  # behind the grasp, moving forward along approach_dir
    np.testing.assert_allclose(tcp[final] - np.outer(along, CABINET.approach_dir)[final], 0.0, atol=1e-9)


def test_the_arc_keeps_the_tool_on_a_circle_about_the_hinge_and_turns_it_by_the_amount(calib, panda):
    pred = demonstrate(CABINET, calib, "open cabinet", samples=10, seed=4)
    quiet = demonstrate(CABINET, calib, "open cabinet", config=QUIET)
    axis = CABINET.hinge_axis
    approach_tool = axis_vector(panda.arms[0].tool_approach_axis)
    completed = _completed(pred)
    assert completed == list(range(10))  # the window runs to the slowest sample's END
    for p, samples in ((pred, completed), (quiet, [0])):
        for k in samples:
            tool = _tool(p, k, panda, calib)
            c = p.meta["sample_contact_step"][k]
            radial = tool.pos_base[c:] - CABINET.hinge_pos
            radial -= np.outer(radial @ axis, axis)
            radius = np.linalg.norm(radial, axis=1)
            assert radius.max() - radius.min() < 0.015
            turned = np.degrees(np.arctan2(np.cross(radial[0], radial[-1]) @ axis, radial[0] @ radial[-1]))
            assert abs(turned - np.degrees(CABINET.amount)) < 5.0, (k, turned)
            a0, a1 = tool.rot_base[c] @ approach_tool, tool.rot_base[-1] @ approach_tool
            assert abs(np.degrees(np.arctan2(np.cross(a0, a1) @ axis, a0 @ a1)) - np.degrees(CABINET.amount)) < 5.0
    # Noise-free, the nominal is exact.
    tool = _tool(quiet, 0, panda, calib)
    radial = tool.pos_base[quiet.contact_step:] - CABINET.hinge_pos
    np.testing.assert_allclose(np.linalg.norm(radial[:, :2], axis=1), 0.25, atol=1e-9)


@pytest.mark.parametrize("ix, direction", [(DRAWER, -X), (LIFT, Z), (PUSH, -Z)], ids=["line", "lift", "push"])
def test_line_lift_and_push_move_the_tool_by_the_amount_along_the_direction(calib, panda, ix, direction):
    held = None  # the nominal grasp orientation
    for config, tol, max_deg in ((QUIET, 1e-9, 1e-6), (DemoConfig(), 0.015, 6.0)):
        pred = demonstrate(ix, calib, "move it", samples=10, seed=5, config=config)
        for k in _completed(pred) if tol > 1e-6 else [0]:
            tool = _tool(pred, k, panda, calib)
            c = pred.meta["sample_contact_step"][k]
            np.testing.assert_allclose(tool.pos_base[-1] - tool.pos_base[c], ix.amount * direction, atol=tol)
            # A translation: the orientation is held (up to the noise) through the manipulation.
            held = tool.rot_base[c] if held is None else held
            cos = (np.einsum("tij,ij->t", tool.rot_base[c:], held) - 1) / 2
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < max_deg


# ---------------------------------------------------------------- timing and speeds


def test_speeds_are_human_like(calib):
    for ix in (CABINET, DRAWER, LIFT, LID):
        pred = demonstrate(ix, calib, "move it", samples=10, seed=6)
        h = 0 if ix.hand == "left" else 1
        for k in range(10):
            past = pred.meta["sample_past_motion"][k].pos_cam
            step = np.linalg.norm(np.diff(pred.trajectory.pos_cam[k, :, h], axis=0), axis=1)
            assert 0.3 <= step.max() * 10 <= 1.5
            assert step.max() < 0.2 and np.linalg.norm(pred.trajectory.pos_cam[k, 0, h] - past[-1, h]) < 0.2


def test_the_approach_profile_starts_and_ends_at_rest(calib):
    pred = demonstrate(CABINET, calib, "open cabinet", config=QUIET)
    past = pred.past_motion.pos_cam[:, 1]
    speed = np.linalg.norm(np.diff(np.vstack([past, pred.trajectory.pos_cam[0, :, 1]]), axis=0), axis=1) * 10
    c = pred.contact_step + len(past)  # index of CONTACT in the joined speeds
    assert speed[0] < 0.01  # before the onset (0.4 s before t0) the hand is still
    assert speed[c - 1] < 0.03 and speed[c] < 0.03  # it slows to a stop at CONTACT
    assert speed.max() > 10 * max(speed[c - 1], speed[c])  # a bell, not a crawl
    assert speed[-1] < 0.03  # and stops at END
    assert 1.8 < peak_rate((2.0, 2.6)) < 2.2  # documentation of the approach shape's peak


def test_past_motion_is_five_frames_that_continue_into_step_zero(calib):
    pred = scripted_prediction("open cabinet", calib, samples=3, seed=7)
    past = pred.past_motion
    np.testing.assert_allclose(past.times_s, [-0.5, -0.4, -0.3, -0.2, -0.1], atol=1e-12)
    assert past.pos_cam.shape == (5, 2, 3) and past.rot_cam.shape == (5, 2, 3, 3)
    joined = np.vstack([past.pos_cam[:, 1], pred.trajectory.pos_cam[0, :4, 1]])
    assert np.abs(np.diff(joined, 2, axis=0)).max() < 0.01  # no kink at t0
    # The hand is already moving towards the grasp (in the camera frame, as observed).
    grasp_cam = np.linalg.inv(calib.T_base_cam_raw) @ np.append(CABINET.grasp_pos, 1.0)
    dist = np.linalg.norm(joined - grasp_cam[:3], axis=1)
    assert np.all(np.diff(dist[2:]) < 0) and dist[3] - dist[5] > 0.02
    # Each sample's own past (for training records) leads into its own step 0.
    # Each sample's own past (for training records) leads into its own future: accelerations
    # stay below 2 m/s² everywhere (a 2 cm second difference at 10 Hz), t0 included.
    for k, own in enumerate(pred.meta["sample_past_motion"]):
        joined = np.vstack([own.pos_cam[:, 1], pred.trajectory.pos_cam[k, :, 1]])
        assert np.linalg.norm(np.diff(joined, 2, axis=0), axis=1).max() < 0.02
    np.testing.assert_array_equal(pred.meta["sample_past_motion"][0].pos_cam, past.pos_cam)


def test_the_other_hand_moves_little(calib):
    for ix in (CABINET, LID):
        pred = demonstrate(ix, calib, "move it", samples=10, seed=8)
        other = 1 if ix.hand == "left" else 0
        for k in range(10):
            path = np.vstack([pred.meta["sample_past_motion"][k].pos_cam[:, other], pred.trajectory.pos_cam[k, :, other]])
            assert np.linalg.norm(path - path[0], axis=1).max() < 0.10


def test_waypoints_and_horizon(calib):
    pred = demonstrate(CABINET, calib, "open cabinet", samples=10, seed=9)
    wps = pred.waypoints
    assert 0 == wps["start"].step < wps["contact"].step < wps["end"].step <= pred.trajectory.num_steps - 1
    # The window runs to the slowest sample's END (here later than the nominal END).
    assert pred.trajectory.num_steps - 1 == max(pred.meta["sample_end_step"]) > wps["end"].step
    assert pred.trajectory.num_steps <= LAST_TRUSTED_STEP + 1
    # The built-in prediction comes in EgoMAN's layout: the same, cut at the nominal END.
    official = scripted_prediction("open cabinet", calib, samples=10, seed=9)
    assert official.trajectory.num_steps == wps["end"].step + 1
    np.testing.assert_array_equal(official.trajectory.pos_cam, pred.trajectory.pos_cam[:, :wps["end"].step + 1])
    np.testing.assert_array_equal(official.trajectory.times_s, pred.trajectory.times_s[:wps["end"].step + 1])
    for wp in wps.values():
        assert wp.time_s == pytest.approx(wp.step / 10) and wp.pos_cam.shape == (2, 3)
    np.testing.assert_allclose(pred.trajectory.times_s, np.arange(pred.trajectory.num_steps) / 10, atol=1e-12)
    # Waypoints are the nominal noise-free trajectory's poses.
    quiet = demonstrate(CABINET, calib, pred.intent, samples=1, config=QUIET)
    for wp in wps.values():
        np.testing.assert_allclose(wp.pos_cam, quiet.trajectory.pos_cam[0, wp.step], atol=1e-12)
        np.testing.assert_allclose(wp.rot_cam, quiet.trajectory.rot_cam[0, wp.step], atol=1e-12)
    # Nominal durations within the documented ranges.
    config = DemoConfig()
    assert config.approach_s[0] <= wps["contact"].time_s <= config.approach_s[1]
    assert config.manipulation_s[0] <= wps["end"].time_s - wps["contact"].time_s <= config.manipulation_s[1]


def test_samples_differ_in_timing_but_share_the_waypoint_steps(calib):
    pred = scripted_prediction("open cabinet", calib, samples=10, seed=10)
    contact = pred.meta["sample_contact_step"]
    assert contact.max() - contact.min() >= 1
    assert contact[0] == pred.contact_step  # sample 0 is the nominal
    nominal = pred.meta["sample_contact_s"][0]
    assert np.all(np.abs(pred.meta["sample_contact_s"] / nominal - 1) <= 0.15 + 1e-9)
    spread = np.linalg.norm(pred.trajectory.pos_cam[:, pred.contact_step, 1] - pred.waypoints["contact"].pos_cam[1], axis=1)
    assert 0.0 < spread.max() < 0.10


@pytest.mark.parametrize("ix", [CABINET, DRAWER, LID], ids=["arc", "line", "lid"])
def test_the_window_runs_to_the_slowest_end_and_earlier_samples_hold_still(calib, panda, ix):
    """No sample is cut mid-manipulation: each one's END lies in the window, it completes its
    manipulation by then, and from its END on both wrists stand still (noise included)."""
    pred = demonstrate(ix, calib, "move it", samples=10, seed=16)
    ends, last = pred.meta["sample_end_step"], pred.trajectory.num_steps - 1
    assert last == max(ends) <= LAST_TRUSTED_STEP and min(ends) < last  # some finish early
    assert pred.end_step == demonstrate(ix, calib, "move it", samples=1, seed=16).end_step  # nominal waypoints
    assert np.ptp(ends) >= 2
    quiet = demonstrate(ix, calib, "move it", samples=10, seed=16, config=QUIET)
    for k, end in enumerate(ends):
        for p in (pred, quiet):
            traj = p.trajectory
            np.testing.assert_array_equal(traj.pos_cam[k, end:],
                                          np.broadcast_to(traj.pos_cam[k, end], traj.pos_cam[k, end:].shape))
            np.testing.assert_array_equal(traj.rot_cam[k, end:],
                                          np.broadcast_to(traj.rot_cam[k, end], traj.rot_cam[k, end:].shape))
        # Noise-free, its END is the manipulation's end: the tool has moved by the full amount.
        tool = _tool(quiet, k, panda, calib)
        c = quiet.meta["sample_contact_step"][k]
        if ix.motion == "line":
            moved = (tool.pos_base[end] - tool.pos_base[c]) @ ix.direction
            assert moved == pytest.approx(ix.amount, abs=2e-3), k
        else:
            radial = tool.pos_base[[c, end]] - ix.hinge_pos
            radial -= np.outer(radial @ ix.hinge_axis, ix.hinge_axis)
            turned = np.arctan2(np.cross(radial[0], radial[1]) @ ix.hinge_axis, radial[0] @ radial[1])
            assert np.degrees(turned) == pytest.approx(np.degrees(ix.amount), abs=1.0), k
        # The idle wrist's drift ends with the sample (a bell over its own window: it slows to
        # a stop at END rather than being frozen mid-drift).
        other = 0 if ix.hand == "right" else 1
        idle = quiet.trajectory.pos_cam[k, :end + 1, other]
        steps = np.linalg.norm(np.diff(idle, axis=0), axis=1)
        assert steps[-1] < 0.05 * steps.max() + 1e-9, k


def test_a_window_longer_than_the_horizon_is_cut_at_the_last_trusted_step(calib):
    slow = DemoConfig(approach_s=(2.2, 2.2), manipulation_s=(2.0, 2.0))  # nominal END at step 42
    pred = demonstrate(CABINET, calib, "open cabinet", samples=10, seed=17, config=slow)
    assert pred.trajectory.num_steps - 1 == LAST_TRUSTED_STEP < max(pred.meta["sample_end_step"])
    assert pred.end_step <= LAST_TRUSTED_STEP


def test_bimanual_window_runs_to_the_slowest_sample(calib):
    pred = demonstrate_bimanual(_two_hand_lift(), calib, "lift the pot", samples=6, seed=3)
    ends = pred.meta["sample_end_step"]
    assert pred.trajectory.num_steps - 1 == max(max(ends), pred.end_step)
    for k, end in enumerate(ends):
        held = pred.trajectory.pos_cam[k, end:]
        np.testing.assert_array_equal(held, np.broadcast_to(held[0], held.shape))


# ---------------------------------------------------------------- format and determinism


def test_round_trip_through_the_official_pickle(calib, tmp_path):
    pred = scripted_prediction("open cabinet", calib, samples=10, seed=11)  # EgoMAN's layout: cut at END
    assert pred.trajectory.num_steps == pred.end_step + 1
    window = demonstrate(CABINET, calib, "open cabinet", samples=10, seed=11)
    assert window.trajectory.num_steps > pred.trajectory.num_steps  # a slower sample: the whole window is longer
    with pytest.raises(EgomanError, match="END step"):  # which the official layout cannot hold
        write_predictions([window], tmp_path / "window.pkl")
    assert cut_at_end(window).trajectory.num_steps == pred.trajectory.num_steps
    write_predictions([pred], tmp_path / "demo.pkl")
    (back,) = read_predictions(tmp_path / "demo.pkl")
    assert back.intent == pred.intent == "open cabinet with right hand" and back.acting_hands == ("right",)
    np.testing.assert_allclose(back.trajectory.pos_cam, pred.trajectory.pos_cam, atol=1e-4)
    np.testing.assert_allclose(back.trajectory.rot_cam, pred.trajectory.rot_cam, atol=1e-4)
    np.testing.assert_allclose(back.past_motion.pos_cam, pred.past_motion.pos_cam, atol=1e-9)
    for stage, wp in pred.waypoints.items():
        assert back.waypoints[stage].step == wp.step
        np.testing.assert_allclose(back.waypoints[stage].pos_cam, wp.pos_cam, atol=1e-9)
    assert back.action_embedding is None


def test_deterministic_per_seed_and_different_across_seeds(calib):
    a, b = (scripted_prediction("open cabinet", calib, samples=4, seed=12) for _ in range(2))
    c = scripted_prediction("open cabinet", calib, samples=4, seed=13)
    np.testing.assert_array_equal(a.trajectory.pos_cam, b.trajectory.pos_cam)
    np.testing.assert_array_equal(a.trajectory.rot_cam, b.trajectory.rot_cam)
    np.testing.assert_array_equal(a.past_motion.pos_cam, b.past_motion.pos_cam)
    n = min(a.trajectory.num_steps, c.trajectory.num_steps)  # each window runs to its slowest sample
    assert np.abs(a.trajectory.pos_cam[:, :n] - c.trajectory.pos_cam[:, :n]).max() > 0.005
    assert np.abs(a.trajectory.pos_cam[1:] - a.trajectory.pos_cam[:1]).max() > 0.005  # samples differ


def test_all_rotations_are_orthonormal(calib):
    pred = demonstrate(LID, calib, "close the lid", samples=10, seed=14)
    rots = [pred.trajectory.rot_cam.reshape(-1, 3, 3), pred.past_motion.rot_cam.reshape(-1, 3, 3),
            np.concatenate([wp.rot_cam for wp in pred.waypoints.values()])]
    for R in rots:
        np.testing.assert_allclose(np.einsum("nij,nkj->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_prediction_fields(calib):
    pred = demonstrate(LID, calib, "close the lid", samples=3, seed=15)
    assert pred.intent == "close the lid with left hand" and pred.acting_hands == ("left",)
    assert pred.source == "scripted:close the lid with left hand#seed15"
    assert pred.meta["scripted"] is True and pred.action_embedding is None
    window = max(pred.end_step, *pred.meta["sample_end_step"])
    assert pred.trajectory.pos_cam.shape == (3, window + 1, 2, 3)
    # A two-handed intent whose Interaction describes one hand (robosuite's two-arm lift):
    # the text is kept, the Interaction's hand acts and the other rests.
    both = demonstrate(LIFT, calib, "lift the pot with both hands", samples=1)
    assert both.intent == "lift the pot with both hands" and both.acting_hands == ("right",)


# ---------------------------------------------------------------- the built-in intents, errors, profiles


def test_scripted_prediction_intents(calib):
    pred = scripted_prediction("Open the cabinet with left hand", calib, samples=2)
    assert pred.acting_hands == ("left",) and pred.intent == "Open the cabinet with left hand"
    with pytest.raises(EgomanError, match="no built-in demonstration"):
        scripted_prediction("make coffee", calib)
    with pytest.raises(EgomanError, match="one-handed"):
        scripted_prediction("open cabinet with both hands", calib)


def test_errors(calib):
    with pytest.raises(EgomanError, match="names the left hand"):
        demonstrate(CABINET, calib, "open cabinet with left hand")
    with pytest.raises(EgomanError, match="hinge"):
        demonstrate(replace(CABINET, hinge_pos=None), calib, "open cabinet")
    with pytest.raises(EgomanError, match="direction"):
        demonstrate(replace(DRAWER, direction=None), calib, "pull")
    with pytest.raises(EgomanError, match="unknown interaction motion"):
        demonstrate(replace(DRAWER, motion="twist"), calib, "twist")
    with pytest.raises(EgomanError, match="parallel"):
        demonstrate(replace(DRAWER, closing_dir=-X), calib, "pull")
    with pytest.raises(EgomanError, match="samples"):
        demonstrate(CABINET, calib, "open cabinet", samples=0)
    with pytest.raises(ValueError, match="horizon"):
        DemoConfig(approach_s=(1.0, 2.5), manipulation_s=(1.0, 2.0))


def test_bell_profiles():
    s = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(bell(s, 1.0, MINIMUM_JERK), 10 * s**3 - 15 * s**4 + 6 * s**5, atol=1e-12)
    assert peak_rate(MINIMUM_JERK) == pytest.approx(1.875, abs=1e-4)
    np.testing.assert_array_equal(bell(np.array([-1.0, 3.0]), 2.0, (2.0, 2.6)), [0.0, 1.0])
    early = np.argmax(np.gradient(bell(s, 1.0, (2.0, 2.6))))
    assert 38 <= early <= 48  # peak speed before the middle, like a human reach


# ---------------------------------------------------------------- two hands


def _two_hand_lift():
    """A pot's two handles, 0.4 m apart, each taken from above and lifted 0.15 m."""
    return {hand: Interaction(hand, np.array([0.55, y, 0.15]), -Z, X, "lift", 0.15)
            for hand, y in (("left", 0.20), ("right", -0.20))}


def test_bimanual_both_hands_act_on_one_timeline(calib):
    interactions = _two_hand_lift()
    robot = load_robot("panda_bimanual")
    pred = demonstrate_bimanual(interactions, calib, "lift the pot with both hands", samples=1, config=QUIET)
    assert pred.acting_hands == ("left", "right") and pred.intent == "lift the pot with both hands"
    tools = {arm.hand: arm for arm in retarget(pred, 0, robot, calib).arms}
    for hand, ix in interactions.items():  # the nominal sample: each tool on its own grasp at CONTACT and lifted at END
        assert tools[hand].acting
        np.testing.assert_allclose(tools[hand].pos_base[pred.contact_step], ix.grasp_pos, atol=1e-6)
        np.testing.assert_allclose(tools[hand].pos_base[pred.end_step], ix.grasp_pos + 0.15 * Z, atol=1e-6)
    # Each reach starts in front of its own arm (mirrored y).
    start = {hand: tools[hand].pos_base[0] for hand in tools}
    assert start["left"][1] > 0.2 and start["right"][1] < -0.2


def test_bimanual_samples_share_contact_and_end_across_hands(calib):
    pred = demonstrate_bimanual(_two_hand_lift(), calib, "lift the pot", samples=6, seed=3)
    assert pred.intent == "lift the pot with both hands"
    assert pred.meta["sample_contact_s"].shape == (6,)  # one contact (and end) time per sample, for both hands
    assert np.ptp(pred.meta["sample_contact_s"]) > 0  # samples still differ in timing
    again = demonstrate_bimanual(_two_hand_lift(), calib, "lift the pot", samples=6, seed=3)
    np.testing.assert_array_equal(pred.trajectory.pos_cam, again.trajectory.pos_cam)


def test_bimanual_needs_one_interaction_per_hand_and_a_two_hand_intent(calib):
    interactions = _two_hand_lift()
    with pytest.raises(EgomanError):
        demonstrate_bimanual({"right": interactions["right"]}, calib, "lift the pot")
    with pytest.raises(EgomanError):
        demonstrate_bimanual({"left": interactions["right"], "right": interactions["left"]}, calib, "lift the pot")
    with pytest.raises(EgomanError):
        demonstrate_bimanual(interactions, calib, "lift the pot with left hand")
