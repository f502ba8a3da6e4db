"""Our policy types for lerobot: importing this package registers them with lerobot's config
registry and factory. `lerobot-eval` finds them through the env's discovery path
(`--env.discover_packages_path=egoman_robot.envs.lerobot` imports this package).

- `egoman_act` (configuration_egoman_act.py, modeling_egoman_act.py): lerobot's ACT with the
  normalization of its vision backbone chosen (`backbone_norm`). lerobot's ACT freezes its
  ResNet's batch norms for pretrained weights; trained from scratch, as here, frozen batch norms
  are the identity, so its backbone learns with no normalization at all.
"""

from egoman_robot.lerobot_policies.configuration_egoman_act import BACKBONE_NORMS, BackboneNorm, EgomanACTConfig
from egoman_robot.lerobot_policies.modeling_egoman_act import EgomanACTPolicy

__all__ = ["BACKBONE_NORMS", "BackboneNorm", "EgomanACTConfig", "EgomanACTPolicy"]
