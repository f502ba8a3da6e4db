"""`egoman_act`: lerobot's ACT configuration and the normalization of its vision backbone."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.act.configuration_act import ACTConfig

# "frozen_batch": lerobot's own (FrozenBatchNorm2d: fixed statistics, right for pretrained weights,
# the identity from scratch); "group": GroupNorm of 16 channels a group, trained with the backbone.
BackboneNorm = Literal["frozen_batch", "group"]
BACKBONE_NORMS: tuple[BackboneNorm, ...] = get_args(BackboneNorm)
GROUP_CHANNELS = 16  # channels per GroupNorm group (as lerobot's diffusion policy groups them)


@PreTrainedConfig.register_subclass("egoman_act")
@dataclass
class EgomanACTConfig(ACTConfig):
    """ACTConfig with `backbone_norm`; the backbone starts from scratch unless weights are named."""

    pretrained_backbone_weights: str | None = None
    backbone_norm: str = "group"  # a BackboneNorm (draccus, which loads the config, cannot decode a Literal)

    def __post_init__(self):
        super().__post_init__()
        if self.backbone_norm not in BACKBONE_NORMS:
            raise ValueError(f"backbone_norm must be one of {', '.join(BACKBONE_NORMS)}, not {self.backbone_norm!r}")
        if self.backbone_norm == "group" and self.pretrained_backbone_weights is not None:
            raise ValueError(f"backbone_norm 'group' trains the backbone's normalization from scratch; pretrained "
                             f"weights {self.pretrained_backbone_weights!r} come with batch-norm statistics")
