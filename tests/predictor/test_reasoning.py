"""The reasoning module's heads and the paper's losses (egoman-format.md §2.1)."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from egoman_robot.egoman.format import MISSING
from egoman_robot.egoman.rotations import matrix_to_rot6d_rows
from egoman_robot.predictor.backbones.small import SmallBackbone
from egoman_robot.predictor.config import SmallBackboneConfig
from egoman_robot.predictor.reasoning import (
    ReasoningModule,
    action_loss,
    geodesic_angle,
    reasoning_loss,
    waypoint_loss,
)


def _rows(n=4, seed=0):
    rng = np.random.default_rng(seed)
    rows = np.zeros((n, 23), np.float32)
    rows[:, 0] = rng.uniform(0.1, 0.9, n)
    rows[:, 1:7] = rng.normal(0, 0.3, (n, 6))
    rows[:, 7:11] = rng.uniform(0, 224, (n, 4))
    R = Rotation.random(2 * n, random_state=seed).as_matrix().reshape(n, 2, 3, 3)
    rows[:, 11:23] = matrix_to_rot6d_rows(R).reshape(n, 12)
    return torch.from_numpy(rows)


def test_waypoint_loss_is_zero_at_the_target_and_grows_with_the_error():
    gt = _rows()
    assert float(waypoint_loss(gt.clone(), gt, 224.0)) == pytest.approx(0.0, abs=1e-5)
    near, far = gt.clone(), gt.clone()
    near[:, 1:7] += 0.01
    far[:, 1:7] += 0.2
    l_near, l_far = float(waypoint_loss(near, gt, 224.0)), float(waypoint_loss(far, gt, 224.0))
    assert 0 < l_near < l_far
    # 3D Huber with beta 0.07 m, weight 2: a 0.2 m error is in the linear part: 2 * (0.2 - 0.035)
    assert l_far == pytest.approx(2 * (0.2 - 0.035), rel=1e-3)


def test_missing_entries_are_not_supervised():
    gt = _rows()
    gt[:, 0] = MISSING  # START-like rows: no time
    gt[:, 1:4] = MISSING  # left hand xyz missing
    pred = gt.clone()
    pred[:, 0] = 0.5
    pred[:, 1:4] = 3.0  # wildly wrong where nothing is supervised
    pred[:, 4:7] = gt[:, 4:7]
    pred[:, 7:] = gt[:, 7:]
    loss, parts = waypoint_loss(pred, gt, 224.0, return_parts=True)
    assert float(loss) == pytest.approx(0.0, abs=1e-5)
    assert float(parts["time"]) == 0.0


def test_geodesic_angle_matches_the_rotation_between():
    R1 = Rotation.random(random_state=1).as_matrix()
    R2 = R1 @ Rotation.from_rotvec([0, 0, math.radians(30)]).as_matrix()
    a = torch.from_numpy(matrix_to_rot6d_rows(np.stack([R1, R2])))
    assert float(geodesic_angle(a[0], a[1])) == pytest.approx(math.radians(30), abs=1e-5)


def test_action_loss_switches_from_cosine_to_info_nce_at_ten():
    g = torch.nn.functional.normalize(torch.randn(12, 384, generator=torch.Generator().manual_seed(0)), dim=-1)
    assert float(action_loss(g[:3], g[:3])) == pytest.approx(0.0, abs=1e-6)  # 1 - cos
    nce_right = float(action_loss(g, g))  # InfoNCE over 12: the right pairs dominate at tau 0.07
    nce_shuffled = float(action_loss(g.roll(1, 0), g))
    assert 0 < nce_right < 0.01 < math.log(12) < nce_shuffled
    missing = torch.full((4, 384), MISSING)
    assert float(action_loss(g[:4], missing)) == 0.0


def test_reasoning_module_outputs_and_loss_backpropagates(encoded):
    torch.manual_seed(0)
    module = ReasoningModule(SmallBackbone(SmallBackboneConfig(image_size=32, channels=(16, 16))), head_hidden=32)
    batch = encoded.batch(range(8))
    tokens, out = module(batch)
    assert tokens.waypoints.shape == (8, 3, 23) and tokens.action_embedding.shape == (8, 384)
    assert torch.allclose(tokens.action_embedding.norm(dim=-1), torch.ones(8), atol=1e-5)
    loss, parts = reasoning_loss(tokens, out, batch["target_waypoints"], batch["target_act"], encoded.uv_scale)
    assert set(parts) == {"start", "contact", "end", "act"} and math.isfinite(float(loss))
    loss.backward()
    for sub in (module.backbone.image_encoder, module.backbone.past_encoder, module.contact_head, module.act_head):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in sub.parameters())
