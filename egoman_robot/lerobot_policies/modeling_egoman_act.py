"""`egoman_act`: lerobot's ACT policy with its vision backbone's normalization as configured."""

from __future__ import annotations

from lerobot.policies.act.modeling_act import ACTPolicy
from torch import nn
from torchvision.ops.misc import FrozenBatchNorm2d

from egoman_robot.lerobot_policies.configuration_egoman_act import GROUP_CHANNELS, EgomanACTConfig


def group_norms(module: nn.Module) -> None:
    """Replace every FrozenBatchNorm2d under `module` by a GroupNorm over the same channels
    (GROUP_CHANNELS a group, affine, initialized to the identity)."""
    for name, child in module.named_children():
        if isinstance(child, FrozenBatchNorm2d):
            channels = child.weight.numel()
            setattr(module, name, nn.GroupNorm(max(1, channels // GROUP_CHANNELS), channels))
        else:
            group_norms(child)


class EgomanACTPolicy(ACTPolicy):
    """ACT (lerobot's model, training loss and inference, temporal ensembling included); with
    backbone_norm "group" its ResNet normalizes with GroupNorm instead of frozen batch norms."""

    config_class = EgomanACTConfig
    name = "egoman_act"

    def __init__(self, config: EgomanACTConfig, **kwargs):
        super().__init__(config, **kwargs)
        if config.backbone_norm == "group" and config.image_features:
            group_norms(self.model.backbone)
