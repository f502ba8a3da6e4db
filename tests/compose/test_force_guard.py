"""The force guard's bookkeeping: a target followed by a push over the limit is refused, the arm
is held, and the target is tried again every retry_steps control steps until the push is gone."""

import pytest

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.force_guard import ForceGuard, guard_limit, rollout_guard
from egoman_robot.errors import EgomanError


def test_a_push_over_the_limit_holds_the_arm_until_a_retry_goes_through():
    guard = ForceGuard(limit_n=100.0, retry_steps=3)
    sent = []
    for force in (10.0, 150.0, 20.0, 20.0, 20.0, 130.0, 20.0, 20.0, 20.0, 20.0):
        tried = guard.trying()
        sent.append((tried, guard.after_step(force, tried)))
    assert sent == [(True, True), (True, False),  # accepted; refused (150 N)
                    (False, False), (False, False), (False, False),  # held for 3 steps
                    (True, False),  # retried: 130 N, refused again
                    (False, False), (False, False), (False, False), (True, True)]  # held, retried, accepted
    guard.reset()
    assert guard.trying() and not guard.holding


def test_the_guard_is_the_compliant_rollouts_and_refuses_bad_values():
    assert guard_limit("compliant") == RolloutConfig.force_guard_n and guard_limit("stiff") is None
    assert rollout_guard(None, 0.1, 0.01) is None
    assert rollout_guard(80.0, 0.1, 0.01) == ForceGuard(80.0, 10)
    with pytest.raises(EgomanError, match="limit must be > 0 N, not -1"):
        ForceGuard(-1.0, 3)
    with pytest.raises(EgomanError, match="retry must be >= 1 control step, not 0"):
        ForceGuard(100.0, 0)
