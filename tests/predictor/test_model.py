"""EgomanModel: the full model, FM-base and the static baseline; the small backbone."""

import torch

from egoman_robot.predictor.backbones.small import SmallBackbone
from egoman_robot.predictor.config import PredictorConfig, SmallBackboneConfig
from egoman_robot.predictor.layouts import pre_to_fm
from egoman_robot.predictor.model import EgomanModel, fm_base_valid, waypoint_tokens
from egoman_robot.predictor.motion_expert import sample

TINY = PredictorConfig(backbone=SmallBackboneConfig(image_size=32, channels=(16, 16), hidden_dim=32, layers=1),
                       head_hidden=32)


def _model():
    torch.manual_seed(0)
    return EgomanModel(TINY).eval()


def test_backbone_reads_image_intent_and_past(encoded):
    bb = SmallBackbone(TINY.backbone).eval()
    batch = encoded.batch([0, 1])
    h = bb(batch).hidden
    assert h.shape == (2, 4, 32)
    for key, change in (("image", lambda x: 1 - x), ("intent_embedding", lambda x: -x), ("past", lambda x: x + 0.1)):
        other = dict(batch, **{key: change(batch[key])})
        assert (bb(other).hidden - h).abs().max() > 1e-4, key


def test_precomputed_features_replace_the_cnn(encoded):
    bb = SmallBackbone(SmallBackboneConfig(hidden_dim=32, layers=1, feature_dim=1024)).eval()
    batch = dict(encoded.batch([0, 1]), image_feature=torch.randn(2, 1024))
    out = bb(batch)
    assert out.hidden.shape == (2, 4, 32) and torch.equal(out.image_feature, batch["image_feature"])
    assert not hasattr(bb, "image_encoder")


def test_variants(encoded):
    m = _model()
    batch = encoded.batch([0, 1, 2])
    tokens, static = m.trajectories(batch, "static", samples=4, steps=3)
    assert static.shape == (3, 4, 50, 18)
    assert torch.allclose(static[:, 2, 17], pre_to_fm(batch["past"][:, -1]))  # the last observed pose, held
    for variant in ("full", "fm-base"):
        _, fut = m.trajectories(batch, variant, samples=4, steps=3, generator=torch.Generator().manual_seed(0))
        assert fut.shape == (3, 4, 50, 18) and torch.isfinite(fut).all()


def test_fm_base_ignores_the_waypoint_tokens(encoded):
    m = _model()
    batch = encoded.batch([0, 1])
    tokens, out = m.reasoning(batch)
    cond = m.motion_condition(tokens, out.image_feature, batch["past"])
    cond["context_valid"] = fm_base_valid(2, m.cfg.motion.context_len, torch.device("cpu"))
    x0 = torch.randn(2, 50, 18)
    a = sample(m.fm_base, num_samples=1, steps=2, x0=x0, **cond)
    cond["waypoints"] = cond["waypoints"] + 1.0
    b = sample(m.fm_base, num_samples=1, steps=2, x0=x0, **cond)
    assert torch.allclose(a, b, atol=1e-6)
    del cond["context_valid"]  # the full model does read them
    c = sample(m.fm_base, num_samples=1, steps=2, x0=x0, **cond)
    assert (c - b).abs().max() > 1e-4


def test_waypoint_tokens_use_the_official_steps():
    rows = torch.zeros(2, 3, 23)
    rows[:, 1, 0], rows[:, 2, 0] = torch.tensor([0.2, -0.5]), torch.tensor([0.5, 1.7])
    rows[:, :, 1:4] = 1.0  # left xyz
    tok, steps = waypoint_tokens(rows)
    assert steps.tolist() == [[0, 9, 22], [0, 0, 45]]  # round(45 clip(tau, 0, 1)); START = 0
    assert torch.all(tok[..., 0:3] == 1.0) and tok.shape == (2, 3, 18)


def test_a_feature_model_predicts_from_given_vectors_and_asks_for_them_otherwise():
    import numpy as np
    import pytest

    from egoman_robot.errors import EgomanError
    from egoman_robot.predictor.predict import Predictor, PredictorInput

    torch.manual_seed(0)
    cfg = PredictorConfig(backbone=SmallBackboneConfig(hidden_dim=32, layers=1, feature_dim=16), head_hidden=32)
    predictor = Predictor(EgomanModel(cfg))
    image = np.zeros((32, 32, 3), np.uint8)
    a = PredictorInput(image, "open cabinet with right hand", image_feature=np.ones(16, np.float32))
    b = PredictorInput(image, "open cabinet with right hand", image_feature=-np.ones(16, np.float32))
    pa, pb = predictor.predict([a, b], samples=1, steps=2)
    assert not np.allclose(pa.waypoints["contact"].pos_cam, pb.waypoints["contact"].pos_cam)  # the vector is read
    with pytest.raises(EgomanError, match="precomputed 16-d image features"):
        predictor.predict([PredictorInput(image, "open cabinet with right hand")], samples=1, steps=2)
