"""The whole predictor over a tiny random Qwen-VL backbone: every training stage runs, the
four trajectory tokens' outputs come out, and the motion expert samples from them."""

import pytest
import torch
from tiny_qwen import tiny_qwen_vl  # loaded by path in tests/predictor/conftest.py

from egoman_robot.predictor.config import PredictorConfig, TrainConfig
from egoman_robot.predictor.model import EgomanModel
from egoman_robot.predictor.train import train


@pytest.mark.parametrize("kind", ["qwen2_5_vl", "qwen3_vl"])
def test_tiny_qwen_predictor_trains_every_stage_and_predicts(kind, encoded, tmp_path):
    torch.manual_seed(0)
    model = EgomanModel(PredictorConfig(head_hidden=32), backbone=tiny_qwen_vl(kind))
    cfg = TrainConfig(steps={"reason": 3, "motion": 2, "joint": 2, "fm-base": 2}, batch_size=2, log_every=1,
                      val_every=1000, checkpoint_every=1000)
    summary = train(model, encoded, tmp_path, cfg, log=lambda *a: None)
    assert all(summary["stages"][s]["steps"] > 0 for s in ("reason", "motion", "joint", "fm-base"))
    assert "ce" in (tmp_path / "loss_log.jsonl").read_text()  # the language model's answer loss is trained
    model.eval()
    tokens, futures = model.trajectories(encoded.batch([0, 1]), "full", samples=2, steps=2)
    assert tokens.waypoints.shape == (2, 3, 23) and tokens.action_embedding.shape == (2, 384)
    assert futures.shape == (2, 2, 50, 18) and torch.isfinite(futures).all()
