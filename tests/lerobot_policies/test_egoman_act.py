"""egoman_act: lerobot's ACT with its vision backbone's normalization chosen. "frozen_batch" is
lerobot's ACT itself (the same tensors, the same actions); "group" replaces every frozen batch
norm by a GroupNorm that learns; the type is known to lerobot's factory once imported."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.act.modeling_act import ACTPolicy
from torch import nn
from torchvision.ops.misc import FrozenBatchNorm2d

from egoman_robot.lerobot_policies import EgomanACTConfig, EgomanACTPolicy
from egoman_robot.lerobot_policies.configuration_egoman_act import GROUP_CHANNELS

SMALL = {"chunk_size": 4, "n_action_steps": 4, "dim_model": 32, "n_heads": 2, "dim_feedforward": 64,
         "n_encoder_layers": 1, "n_vae_encoder_layers": 1, "latent_dim": 8, "pretrained_backbone_weights": None}
IMAGE = "observation.images.front"


def _features(cfg):
    cfg.input_features = {"observation.state": PolicyFeature(FeatureType.STATE, (3,)),
                          IMAGE: PolicyFeature(FeatureType.VISUAL, (3, 32, 32))}
    cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (3,))}
    return cfg


def _batch():
    g = torch.Generator().manual_seed(0)
    return {"observation.state": torch.randn(2, 3, generator=g), IMAGE: torch.rand(2, 3, 32, 32, generator=g),
            "action": torch.randn(2, 4, 3, generator=g), "action_is_pad": torch.zeros(2, 4, dtype=torch.bool)}


def test_frozen_batch_is_lerobots_act():
    torch.manual_seed(0)
    ours = EgomanACTPolicy(_features(EgomanACTConfig(backbone_norm="frozen_batch", **SMALL)))
    theirs = ACTPolicy(_features(ACTConfig(**SMALL)))
    assert ours.state_dict().keys() == theirs.state_dict().keys()
    theirs.load_state_dict(ours.state_dict())
    ours.eval()
    theirs.eval()
    batch = _batch()
    with torch.no_grad():
        assert torch.equal(ours.predict_action_chunk(batch), theirs.predict_action_chunk(batch))


def test_group_norm_replaces_every_frozen_batch_norm_and_learns():
    policy = EgomanACTPolicy(_features(EgomanACTConfig(**SMALL)))
    backbone = policy.model.backbone
    assert not any(isinstance(m, FrozenBatchNorm2d) for m in backbone.modules())
    norms = [m for m in backbone.modules() if isinstance(m, nn.GroupNorm)]
    assert len(norms) == 20 and {m.num_channels // m.num_groups for m in norms} == {GROUP_CHANNELS}
    # Its scale and shift are parameters that train (lerobot's frozen norms are buffers).
    loss, _ = policy.forward(_batch())
    loss.backward()
    assert all(m.weight.grad is not None and m.weight.grad.abs().sum() > 0 for m in norms)
    names = {n for n, _ in policy.named_parameters()}
    assert "model.backbone.bn1.weight" in names


def test_the_type_is_registered_and_checked():
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class

    assert PreTrainedConfig.get_choice_class("egoman_act") is EgomanACTConfig
    assert get_policy_class("egoman_act") is EgomanACTPolicy
    with pytest.raises(ValueError, match="must be one of frozen_batch, group, not 'batch'"):
        EgomanACTConfig(backbone_norm="batch")
    with pytest.raises(ValueError, match="pretrained weights 'ResNet18_Weights.IMAGENET1K_V1' come with batch-norm"):
        EgomanACTConfig(pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1")
