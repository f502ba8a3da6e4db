import dataclasses

import numpy as np
import pytest

from egoman_robot.timing.limits import JointLimits


def test_arrays_are_float_copies_and_read_only(panda):
    qd = panda.qd.copy()
    limits = JointLimits(qd, panda.qdd, panda.qddd, panda.tau_max)
    qd[0] = 99.0  # the caller's array changing must not change the limits
    assert limits.qd_max[0] == 2.175
    assert limits.num_joints == 7
    with pytest.raises(ValueError):
        limits.qdd_max[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        limits.qd_max = qd


@pytest.mark.parametrize(
    "args, match",
    [
        (([1, 1], [1, 1, 1], [1, 1]), "qdd_max has 3"),
        (([1, -1], [1, 1], [1, 1]), "qd_max must be finite and > 0"),
        (([1, 1], [1, 0], [1, 1]), "qdd_max must be finite and > 0"),
        (([1, 1], [1, 1], [1, np.inf]), "qddd_max must be finite"),
        (([1, 1], [1, 1], [1, 1], [1, 1, 1]), "tau_max has 3"),
        (([], [], []), "non-empty"),
    ],
)
def test_invalid_limits_are_rejected(args, match):
    with pytest.raises(ValueError, match=match):
        JointLimits(*args)


def test_scaled_scales_kinematics_not_torque(panda):
    limits = panda.limits_tau.scaled(2.0)
    assert limits.qd_max[4] == pytest.approx(5.22)
    assert limits.qddd_max[1] == pytest.approx(7500)
    assert limits.tau_max[0] == 87.0
    assert panda.limits_tau.without_torque().tau_max is None


def test_from_spec_reads_arm_and_stacked_robot_specs(panda):
    arm = type("Arm", (), {"qd_max": panda.qd, "qdd_max": panda.qdd, "qddd_max": panda.qddd, "tau_max": panda.tau_max})

    class Robot:  # a bimanual RobotSpec stacks its arms' arrays
        def stacked(self, name):
            return np.concatenate([getattr(arm, name)] * 2)

    assert np.array_equal(JointLimits.from_spec(arm()).tau_max, panda.tau_max)
    assert JointLimits.from_spec(Robot()).num_joints == 14
