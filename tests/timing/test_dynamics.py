import mujoco
import numpy as np
import pinocchio as pin
import pytest

from egoman_robot.timing.dynamics import ArmDynamics, robosuite_robots_dir


@pytest.mark.parametrize("robot, nq", [("panda", 7), ("ur5e", 6), ("iiwa", 7)])
def test_robosuite_arms_load(robot, nq):
    dyn = ArmDynamics.from_robosuite(robot)
    assert dyn.num_joints == nq and len(dyn.joint_names) == nq
    # Bent at the shoulder, gravity loads it with tens of N m: the inertias were read.
    q = np.zeros(nq)
    q[1] = 0.5 if robot != "ur5e" else -1.0
    assert 10.0 < np.max(np.abs(dyn.gravity(q))) < 100.0


@pytest.mark.parametrize("robot", ["panda", "ur5e", "iiwa"])
def test_inverse_dynamics_matches_mujoco_on_the_same_file(robot):
    dyn = ArmDynamics.from_robosuite(robot)
    model = mujoco.MjModel.from_xml_path(str(robosuite_robots_dir() / robot / "robot.xml"))
    # Switch off what Pinocchio does not model: joint-limit and friction-loss constraints,
    # joint damping and springs (0.1 N m s/rad damping on the Panda, friction loss on UR5e).
    off = mujoco.mjtDisableBit
    model.opt.disableflags |= off.mjDSBL_CONSTRAINT | off.mjDSBL_DAMPER | off.mjDSBL_SPRING
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.uniform(-1, 1, dyn.num_joints) for _ in range(3))
    data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(model, data)
    assert np.max(np.abs(data.qfrc_inverse)) > 1.0
    assert np.allclose(dyn.inverse_dynamics(q, qd, qdd), data.qfrc_inverse, atol=1e-6)


def test_rnea_equals_mass_matrix_form():
    dyn = ArmDynamics.from_robosuite("panda")
    rng = np.random.default_rng(2)
    q, qd, qdd = (rng.uniform(-1, 1, 7) for _ in range(3))
    mass = pin.crba(dyn.model, dyn.data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    nle = pin.nonLinearEffects(dyn.model, dyn.data, q, qd)
    assert np.allclose(dyn.inverse_dynamics(q, qd, qdd), mass @ qdd + nle, atol=1e-9)
    assert dyn.torques(np.tile(q, (3, 1)), np.tile(qd, (3, 1)), np.tile(qdd, (3, 1))).shape == (3, 7)


def test_unknown_robot_lists_the_known_ones():
    with pytest.raises(ValueError, match="known: .*panda"):
        ArmDynamics.from_robosuite("r2d2")
